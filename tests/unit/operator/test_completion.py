from __future__ import annotations

from zenfleet_operator.completion import candidates, complete
from zenfleet_operator.console import console_verbs

VERBS = console_verbs(world=False)


def test_verbs_ids_and_argument_words_complete() -> None:
    ids = ["a1", "a2", "b1"]
    assert candidates("go", ids, verbs=VERBS, world=False) == ["goto"]
    assert complete("go", ids, verbs=VERBS, world=False) == "goto "
    assert candidates("goto ", ids, verbs=VERBS, world=False) == ["a1", "a2", "all", "b1"]
    assert complete("goto a", ids, verbs=VERBS, world=False) == "goto a"  # a1, a2, all
    assert complete("stop b", ids, verbs=VERBS, world=False) == "stop b1 "
    assert complete("disable a1 d", ids, verbs=VERBS, world=False) == "disable a1 d"
    assert candidates("disable a1 d", ids, verbs=VERBS, world=False) == ["drive", "dtg"]
    assert complete("gripper a1 o", ids, verbs=VERBS, world=False) == "gripper a1 open "
    assert complete("logs b", ids, verbs=VERBS, world=False) == "logs b1 "
    assert candidates("goto a1 3", ids, verbs=VERBS, world=False) == []
    assert complete("zzz", ids, verbs=VERBS, world=False) == "zzz"


def test_common_prefix_is_completed() -> None:
    ids = ["robot-1", "robot-2"]
    assert complete("stop r", ids, verbs=VERBS, world=False) == "stop robot-"
