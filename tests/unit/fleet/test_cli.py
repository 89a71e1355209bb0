from __future__ import annotations

from importlib.metadata import version

import pytest

from zenfleet import cli


def test_the_foundation_verbs_are_registered() -> None:
    assert {"up", "router", "world", "agent", "scenarios"} <= set(cli.VERBS)


@pytest.mark.parametrize("verb", sorted(cli.VERBS))
def test_every_registered_verb_answers_help(verb: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([verb, "--help"]) == 0
    assert "usage:" in capsys.readouterr().out


def test_no_verb_prints_usage_and_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([]) == 2
    out = capsys.readouterr().out
    for verb in cli.VERBS:
        assert verb in out


def test_help_is_ok(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["--help"]) == 0
    assert cli.main(["agent", "--help"]) == 0
    assert "--id" in capsys.readouterr().out


def test_unknown_verb(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["teleport"]) == 2
    assert capsys.readouterr().err.strip() == (
        f"zenfleet: error: unknown verb 'teleport' (choose from {', '.join(cli.VERBS)})"
    )


@pytest.mark.parametrize(
    ("typed", "meant"), [("operater", "operator"), ("monitr", "monitor"), ("scenario", "scenarios")]
)
def test_a_mistyped_verb_gets_a_did_you_mean(
    typed: str, meant: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main([typed]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"did you mean {meant}?" in err


def test_version_is_the_installed_distributions(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"zenfleet {version('zenfleet')}"


@pytest.mark.parametrize("verb", sorted(cli.VERBS))
def test_every_verbs_help_ends_in_examples(verb: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([verb, "--help"]) == 0
    out = capsys.readouterr().out
    examples = out.split("examples:\n", 1)[1].splitlines()
    assert examples and all(line.startswith(f"  zenfleet {verb}") for line in examples), out


def test_scenarios_lists_builtins(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["scenarios"]) == 0
    assert "default" in capsys.readouterr().out


@pytest.mark.parametrize("verb", sorted(cli.VERBS))
def test_every_verb_takes_the_four_bus_flags(verb: str, capsys: pytest.CaptureFixture[str]) -> None:
    # docs/design.md §6: "Every process takes --connect EP (repeatable), --listen EP, --zenoh-config
    # FILE.json5, --namespace NS".
    assert cli.main([verb, "--help"]) == 0
    out = capsys.readouterr().out
    for flag in ("--connect", "--listen", "--zenoh-config", "--namespace"):
        assert flag in out, (verb, flag)
