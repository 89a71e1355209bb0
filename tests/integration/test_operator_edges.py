"""The operator's rough edges, each fixed: ids in number order, rounded times, logs that say
why they printed nothing and filter by kind, and a warning for agents sent to one point."""

from __future__ import annotations

import json
import re

import pytest

from fleet_harness import Fleet
from operator_harness import operator, start_fleet

pytestmark = pytest.mark.integration


def test_fleet_orders_ids_by_number_and_the_world_status_is_rounded(fleet: Fleet) -> None:
    start_fleet(fleet, ("j10", "j2", "a1"))
    listed = operator(fleet, "fleet", "--json")
    assert listed.returncode == 0, listed.stderr
    assert [a["id"] for a in json.loads(listed.stdout)] == ["a1", "j2", "j10"]
    human = operator(fleet, "fleet")
    rows = [line.split("│")[1].strip() for line in human.stdout.splitlines() if "│" in line]
    assert [r for r in rows if r in ("a1", "j2", "j10")] == ["a1", "j2", "j10"]
    status = operator(fleet, "world", "status")
    assert status.returncode == 0, status.stderr
    t = re.search(r"\bt=([0-9.e+-]+)", status.stdout)
    assert t is not None, status.stdout
    assert len(t.group(1).replace(".", "").lstrip("0")) <= 6, status.stdout  # 6 digits at most


def test_logs_filter_by_kind_and_say_why_nothing_was_printed(fleet: Fleet) -> None:
    start_fleet(fleet, ("a1",))
    states = operator(fleet, "logs", "a1", "--kind", "state", "--json")
    assert states.returncode == 0, states.stderr
    kinds = {json.loads(line)["kind"] for line in states.stdout.splitlines()}
    assert kinds == {"state"}
    human = operator(fleet, "logs", "a1", "--kind", "sensors")
    first = human.stdout.splitlines()[0]
    # one short line: sixteen ranges are summarised, floats have three digits
    assert " sensors pose=[" in first and "… 16 values]" in first and len(first) < 200, first
    nothing = operator(fleet, "logs", "a1", "--since", "999999999")
    assert nothing.returncode == 0 and nothing.stdout == ""
    assert re.fullmatch(
        r"a1: no records from seq 999999999 \(its log holds seq \d+ … \d+\)\n", nothing.stderr
    ), nothing.stderr


def test_a_goto_of_several_agents_to_one_point_warns_on_its_reply(fleet: Fleet) -> None:
    start_fleet(fleet, ("a1", "a2"))
    proc = operator(fleet, "goto", "a*", "5", "3")
    assert proc.returncode == 0, proc.stderr
    assert [line.split(" ", 2)[:2] for line in proc.stdout.splitlines()] == [
        ["a1:", "ok"],
        ["a2:", "ok"],
    ]
    (warning,) = proc.stderr.splitlines()
    assert warning.startswith("zenfleet operator: warning: 2 agents (a1, a2) sent to one point")
    assert "0.4 m" in warning  # the two default bodies' radii
    as_json = json.loads(operator(fleet, "goto", "all", "5", "3", "--json").stdout)
    assert len(as_json["warnings"]) == 1 and as_json["ok"] is True
    alone = operator(fleet, "goto", "a1", "2", "2")
    assert alone.returncode == 0 and alone.stderr == ""
