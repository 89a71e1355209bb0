from __future__ import annotations

import pytest

from zenfleet_agent.logserver import DEFAULT_LIMIT, MAX_LIMIT, BadLogQuery, parse_params


def test_parameters_and_defaults() -> None:
    assert parse_params("") == (0, DEFAULT_LIMIT)
    assert parse_params("since=17;limit=5") == (17, 5)
    assert parse_params(f"limit={MAX_LIMIT}") == (0, MAX_LIMIT)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("since=-1", "since='-1': expected a non-negative integer"),
        ("since=", "expected a non-negative integer"),
        ("limit=0", "limit=0: expected 1..100000"),
        (f"limit={MAX_LIMIT + 1}", "expected 1..100000"),
        ("until=3", "unknown parameter 'until'"),
        ("since=1e3", "expected a non-negative integer"),
    ],
)
def test_bad_parameters(text: str, message: str) -> None:
    with pytest.raises(BadLogQuery) as info:
        parse_params(text)
    assert message in str(info.value)
