from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from zenfleet_operator.grammar import AGENT_VERBS, GrammarError, parse_agent_command


def test_goto_builds_validated_args() -> None:
    request = parse_agent_command("goto", ["a1", "3", "-4.5"])
    assert request.target.text == "a1"
    assert request.command.verb == "goto"
    assert request.command.args == {"x": 3.0, "y": -4.5}
    with_tol = parse_agent_command("goto", ["all", "1", "2", "0.3"])
    assert with_tol.target.kind == "all"
    assert with_tol.command.args == {"x": 1.0, "y": 2.0, "tolerance": 0.3}


def test_layer_switches_and_settings() -> None:
    assert parse_agent_command("disable", ["a*", "oa"]).command.args == {"layer": "oa"}
    assert parse_agent_command("set", ["a1", "speed_scale", "0.5"]).command.args == {
        "name": "speed_scale",
        "value": 0.5,
    }
    assert parse_agent_command("set", ["a1", "flag", "true"]).command.args["value"] is True
    assert parse_agent_command("set", ["a1", "n", "3"]).command.args["value"] == 3
    assert parse_agent_command("gripper", ["a1", "close"]).command.args == {"action": "close"}
    layer = parse_agent_command("layer", ["a1", "patrol", "go", '{"loops":', "2}"])
    assert layer.command.args == {"name": "patrol", "verb": "go", "args": {"loops": 2}}


@pytest.mark.parametrize(
    ("verb", "words", "needle"),
    [
        ("goto", ["a1", "1", "abc"], "bad number 'abc' for Y"),
        ("goto", ["a1", "nan", "1"], "bad number 'nan' for X"),
        ("goto", ["a1", "1"], "goto: missing Y (usage: goto TARGET X Y [TOLERANCE])"),
        ("goto", ["a1"], "goto: missing X Y (usage: goto TARGET X Y [TOLERANCE])"),
        ("set", ["a1"], "set: missing NAME VALUE"),
        ("goto", [], "missing TARGET"),
        ("goto", ["a/1", "1", "2"], "invalid target"),
        ("goto", ["a1", "1", "2", "-1"], "tolerance"),
        ("enable", ["a1", "wings"], "layer"),
        ("gripper", ["a1", "squeeze"], "action"),
        ("stop", ["a1", "now"], "stop: unexpected 'now' at the end (usage: stop TARGET)"),
        ("layer", ["a1", "p", "go", "[1]"], "JSON object"),
        ("fly", ["a1"], "unknown verb 'fly'"),
        ("gotoo", ["a1"], "unknown verb 'gotoo'; did you mean goto?"),
    ],
)
def test_bad_commands_name_the_problem(verb: str, words: list[str], needle: str) -> None:
    with pytest.raises(GrammarError) as info:
        parse_agent_command(verb, words)
    assert needle in str(info.value)
    assert "\n" not in str(info.value)


@given(st.sampled_from(sorted(AGENT_VERBS)), st.lists(st.text(max_size=20), max_size=6))
def test_random_words_parse_or_raise_grammar_error(verb: str, words: list[str]) -> None:
    try:
        request = parse_agent_command(verb, words)
    except GrammarError:
        return
    assert request.command.verb == verb
