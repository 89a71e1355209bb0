from __future__ import annotations

from zenfleet_operator.completion import candidates, complete
from zenfleet_operator.console import console_verbs

VERBS = console_verbs()


def test_verbs_ids_and_argument_words_complete() -> None:
    ids = ["a1", "a2", "b1"]
    assert candidates("go", ids, verbs=VERBS) == ["goto"]
    assert complete("go", ids, verbs=VERBS) == "goto "
    assert candidates("goto ", ids, verbs=VERBS) == ["a1", "a2", "all", "b1"]
    assert complete("goto a", ids, verbs=VERBS) == "goto a"  # a1, a2, all
    assert complete("stop b", ids, verbs=VERBS) == "stop b1 "
    assert complete("disable a1 d", ids, verbs=VERBS) == "disable a1 d"
    assert candidates("disable a1 d", ids, verbs=VERBS) == ["drive", "dtg"]
    assert complete("gripper a1 o", ids, verbs=VERBS) == "gripper a1 open "
    assert complete("logs b", ids, verbs=VERBS) == "logs b1 "
    assert candidates("goto a1 3", ids, verbs=VERBS) == []
    assert complete("zzz", ids, verbs=VERBS) == "zzz"


def test_world_verbs_complete() -> None:
    assert complete("wor", [], verbs=VERBS) == "world "
    assert candidates("world re", [], verbs=VERBS) == ["reset", "resume"]
    assert complete("world p", [], verbs=VERBS) == "world pause "


def test_common_prefix_is_completed() -> None:
    ids = ["robot-1", "robot-2"]
    assert complete("stop r", ids, verbs=VERBS) == "stop robot-"
