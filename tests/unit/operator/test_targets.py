from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from zenfleet_operator.targets import TargetError, parse_target


def test_all_and_star_are_broadcasts() -> None:
    assert parse_target("all").kind == "all"
    assert parse_target("*").kind == "all"
    assert parse_target("*").select(["b", "a"]) == ("a", "b")


def test_glob_selects_matching_ids_only() -> None:
    target = parse_target("a*")
    assert target.kind == "glob"
    assert target.select(["a1", "a2", "b1", "xa"]) == ("a1", "a2")
    assert parse_target("a[12]").select(["a1", "a2", "a3"]) == ("a1", "a2")


def test_plain_id() -> None:
    target = parse_target("a1")
    assert target.kind == "id"
    assert target.select(["a1", "a10"]) == ("a1",)


@pytest.mark.parametrize("text", ["", "a/b", "a@b", "x" * 65, "a*/b", "é"])
def test_bad_targets_are_refused(text: str) -> None:
    with pytest.raises(TargetError):
        parse_target(text)


@given(st.text(max_size=80))
def test_any_text_parses_or_raises_target_error(text: str) -> None:
    error = ""
    try:
        target = parse_target(text)
    except TargetError as exc:
        error = str(exc)
    else:
        assert target.kind in ("all", "glob", "id")
    assert "\n" not in error
