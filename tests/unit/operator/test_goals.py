"""The warning a goto of several agents to one point gets on its reply."""

from __future__ import annotations

from zenfleet_operator.goals import goto_warnings, shared_goal_warning


def test_several_agents_to_one_point_are_warned_of() -> None:
    warning = shared_goal_warning((3.0, 3.0), ("a1", "a2", "a3"), {"a1": 0.25})
    assert warning is not None and "\n" not in warning
    assert warning.startswith("3 agents (a1, a2, a3) sent to one point (3, 3)")
    assert "0.45 m" in warning and "at most one of them arrives" in warning
    many = shared_goal_warning((1.0, 2.5), [f"r{i}" for i in range(10)], {})
    assert many is not None and "r5 and 4 more" in many


def test_one_agent_or_another_verb_has_no_warning() -> None:
    asked: list[bool] = []

    def info() -> None:
        asked.append(True)

    assert goto_warnings("goto", ("a1",), {"x": 1.0, "y": 1.0}, info) == []
    assert goto_warnings("stop", ("a1", "a2"), {}, info) == []
    assert not asked  # the world is asked for radii only when there is something to warn of
    assert len(goto_warnings("goto", ("a1", "a2"), {"x": 1.0, "y": 1.0}, info)) == 1
    assert asked == [True]
