"""Every one-shot ``zenfleet operator`` verb against real router, world and agent processes."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable

import pytest

from fleet_harness import REPO, Fleet
from operator_harness import client_of, operator, start_agent, start_fleet, wait_alive
from zenfleet_operator.client import NO_REPLY, FleetClient
from zenfleet_protocol import keys
from zenfleet_protocol.messages import AgentState

pytestmark = pytest.mark.integration


def _json(proc: subprocess.CompletedProcess[str]) -> object:
    assert proc.stdout.strip(), proc.stderr
    return json.loads(proc.stdout)


def _one_line_error(proc: subprocess.CompletedProcess[str], needle: str) -> None:
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert re.match(r"zenfleet operator( [a-z]+)?: error: ", lines[0]), lines
    assert needle in lines[0], lines[0]
    assert "Traceback" not in proc.stderr


def _until_state(
    client: FleetClient,
    agent_id: str,
    check: Callable[[AgentState], bool],
    what: str,
    timeout_s: float = 30.0,
) -> AgentState:
    deadline = time.monotonic() + timeout_s
    start = client.now_s()
    while time.monotonic() < deadline:
        client.poll()
        view = client.view.agents.get(agent_id)
        fresh = view is not None and view.heard_s is not None and view.heard_s >= start
        if fresh and view is not None and view.state is not None and check(view.state):
            return view.state
        client.wait(0.1)
    raise AssertionError(f"timed out waiting for {agent_id}: {what}")


def test_fleet_lists_live_agents_and_bad_input_exits_with_one_line(fleet: Fleet) -> None:
    start_fleet(fleet, ("a1", "a2"))
    proc = operator(fleet, "fleet", "--json")
    assert proc.returncode == 0, proc.stderr
    agents = _json(proc)
    assert isinstance(agents, list)
    assert [a["id"] for a in agents] == ["a1", "a2"]
    for agent in agents:
        assert {"id", "status", "pose", "goal", "enables", "controller"} <= set(agent)
        assert len(agent["pose"]) == 3
        assert agent["layers"] == {}  # no user layers loaded
    human = operator(fleet, "fleet")
    assert human.returncode == 0 and "a1" in human.stdout and "a2" in human.stdout

    junk = fleet.tmp / "junk.db"
    junk.write_bytes(b"not a database" * 100)
    cases = [
        (("goto", "a1", "1", "abc"), 2, "bad number 'abc' for Y"),
        (("goto", "a1", "1"), 2, "goto: missing Y (usage: goto TARGET X Y [TOLERANCE])"),
        (("goto", "a1"), 2, "goto: missing X Y (usage: goto TARGET X Y [TOLERANCE])"),
        (("enable", "a1", "wings"), 2, "layer"),
        (("goto", "zz", "1", "2"), 1, "unknown agent 'zz'"),
        (("stop", "b*"), 1, "no live agent matches b*"),
        (("logs", "a/1"), 2, "invalid agent id"),
        (("logs", "a1", "--since", "-3"), 2, "--since"),
        (("fleet", "--ack-timeout", "0"), 2, "positive"),
        (("teleport",), 2, "invalid choice"),
        (("gotoo", "a1", "1", "2"), 2, "did you mean goto?"),
        (("collect", "--out", str(junk)), 2, "not a usable SQLite store"),
        (("collect", "--out", str(fleet.tmp / "no" / "x.db")), 2, "no such folder"),
        (("collect", "a/b"), 2, "invalid target"),
        (("collect", "--export", "xml"), 2, "invalid choice"),
        (("collect", "--chunk", "200000"), 2, "at most 100000"),
    ]
    for args, code, needle in cases:
        proc = operator(fleet, *args)
        assert proc.returncode == code, (args, proc.stderr)
        _one_line_error(proc, needle)


def test_no_router_and_no_agents(fleet: Fleet) -> None:
    proc = operator(fleet, "fleet")  # nothing listens on the fleet's port yet
    assert proc.returncode == 1
    _one_line_error(proc, "cannot reach a Zenoh router")
    bogus = subprocess.run(
        [sys.executable, "-m", "zenfleet", "operator", "fleet", "--connect", "nowhere"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
        check=False,
    )
    assert bogus.returncode == 2
    _one_line_error(bogus, "invalid endpoint 'nowhere'")
    fleet.start_router()
    for args in (("fleet",), ("stop", "all"), ("collect", "--out", str(fleet.tmp / "x.db"))):
        proc = operator(fleet, *args)
        assert proc.returncode == 1, (args, proc.stderr)
        _one_line_error(proc, "no agents reachable")
    empty = operator(fleet, "fleet", "--json")
    assert empty.returncode == 1 and json.loads(empty.stdout) == []
    no_world = operator(fleet, "world", "status", "--ack-timeout", "1")
    assert no_world.returncode == 1
    _one_line_error(no_world, "the world did not answer")


def test_world_verbs(fleet: Fleet) -> None:
    start_fleet(fleet, ("a1",))
    paused = operator(fleet, "world", "pause", "--json")
    assert paused.returncode == 0, paused.stdout + paused.stderr
    reply = _json(paused)
    assert isinstance(reply, dict)
    assert reply["ok"] is True and reply["id"] == "world" and reply["paused"] is True
    status = _json(operator(fleet, "world", "status", "--json"))
    assert status["paused"] is True and "a1" in status["live"]  # type: ignore[index]
    tick = status["tick"]  # type: ignore[index]
    again = _json(operator(fleet, "world", "status", "--json"))
    assert again["tick"] == tick  # type: ignore[index]  # paused: the clock stands
    resumed = operator(fleet, "world", "resume")
    assert resumed.returncode == 0 and resumed.stdout.startswith("world: ok")
    reset = _json(operator(fleet, "world", "reset", "--json"))
    assert reset["ok"] is True and reset["tick"] <= tick  # type: ignore[index, operator]
    bad = operator(fleet, "world", "explode")
    assert bad.returncode == 2
    _one_line_error(bad, "invalid choice")


def test_agent_verbs_are_acknowledged_per_agent(fleet: Fleet) -> None:
    start_fleet(fleet, ("a1", "a2"), agent_args={"a1": ("--layer", "gripper")})
    with client_of(fleet) as client:
        proc = operator(fleet, "stop", "all", "--json")
        assert proc.returncode == 0, proc.stdout + proc.stderr
        result = _json(proc)
        assert isinstance(result, dict)
        assert [(a["id"], a["ok"]) for a in result["acks"]] == [("a1", True), ("a2", True)]
        _until_state(client, "a2", lambda s: s.status == "stopped", "status stopped")

        proc = operator(fleet, "start", "a1")
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert proc.stdout.startswith("a1: ok")

        proc = operator(fleet, "disable", "a*", "oa", "--json")
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert len(_json(proc)["acks"]) == 2  # type: ignore[index]
        for agent_id in ("a1", "a2"):
            _until_state(client, agent_id, lambda s: not s.enables.oa, "oa disabled")
        proc = operator(fleet, "enable", "all", "oa")
        assert proc.returncode == 0, proc.stdout + proc.stderr
        _until_state(client, "a1", lambda s: s.enables.oa, "oa enabled")

        assert operator(fleet, "set", "a1", "speed_scale", "0.5").returncode == 0
        refused = operator(fleet, "set", "a1", "warp", "9")
        assert refused.returncode == 1
        assert refused.stdout.startswith("a1: error: ") and "warp" in refused.stdout

        assert operator(fleet, "gripper", "a1", "close").returncode == 0
        via_layer = operator(fleet, "layer", "a1", "gripper", "open", "--json")
        assert via_layer.returncode == 0, via_layer.stdout + via_layer.stderr
        assert _json(via_layer)["acks"][0]["layer"] == "gripper"  # type: ignore[index]
        unknown_layer = operator(fleet, "layer", "a1", "patrol", "go")
        assert unknown_layer.returncode == 1 and "patrol" in unknown_layer.stdout
        mixed = operator(fleet, "gripper", "all", "open", "--json")
        assert mixed.returncode == 1  # a2 has no gripper layer
        acks = {a["id"]: a for a in _json(mixed)["acks"]}  # type: ignore[index]
        assert acks["a1"]["ok"] is True
        assert acks["a2"]["ok"] is False and acks["a2"]["replied"] is True


def test_a_silent_agent_is_reported_as_no_reply(fleet: Fleet) -> None:
    start_fleet(fleet, ("a1",))
    assert fleet.probe is not None
    # A liveliness token without a command queryable: an agent the operator may not reach.
    token = fleet.probe.session.liveliness().declare_token(keys.alive_agent("ghost"))
    try:
        proc = operator(fleet, "stop", "all", "--json", "--ack-timeout", "1")
        assert proc.returncode == 1
        acks = {a["id"]: a for a in _json(proc)["acks"]}  # type: ignore[index]
        assert acks["a1"]["ok"] is True
        assert acks["ghost"] == {
            "id": "ghost",
            "verb": "stop",
            "ok": False,
            "error": NO_REPLY,
            "replied": False,
        }
        human = operator(fleet, "start", "ghost", "--ack-timeout", "1")
        assert human.returncode == 1
        assert human.stdout.strip() == f"ghost: {NO_REPLY}"
    finally:
        token.undeclare()


def test_goto_waits_for_arrival_and_times_out(fleet: Fleet) -> None:
    start_fleet(fleet, ("a1", "a2"))
    proc = operator(fleet, "goto", "a1", "2.0", "1.5", "--wait", "--timeout", "60", "--json")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    result = _json(proc)
    assert result["arrived"] == ["a1"] and result["pending"] == []  # type: ignore[index]
    assert "a1" in proc.stderr  # the progress lines (plain, not a terminal)
    late = operator(fleet, "goto", "a2", "8.0", "5.0", "--wait", "--timeout", "0.5")
    assert late.returncode == 1
    assert "a2: not arrived (within 0.5 s)" in late.stdout

    # Ctrl-C ends the wait at once, with exit 1 and the reason
    args = ["goto", "a2", "8.0", "5.0", "--wait", "--timeout", "300", *fleet.bus]
    with subprocess.Popen(
        [sys.executable, "-m", "zenfleet", "operator", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    ) as waiting:
        try:
            assert waiting.stderr is not None
            assert waiting.stderr.readline().startswith("a2 ")  # the first progress line
            waiting.send_signal(signal.SIGINT)
            out, _ = waiting.communicate(timeout=30)
            assert waiting.returncode == 1
            assert "a2: not arrived (received SIGINT)" in out
        finally:
            if waiting.poll() is None:
                waiting.kill()


def test_logs_prints_and_tails_records(fleet: Fleet) -> None:
    start_fleet(fleet, ("a1",))
    proc = operator(fleet, "logs", "a1", "--json")
    assert proc.returncode == 0, proc.stderr
    records = [json.loads(line) for line in proc.stdout.splitlines()]
    seqs = [r["seq"] for r in records]
    assert seqs and seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    assert {"agent", "seq", "tick", "t", "kind", "data"} <= set(records[0])
    since = operator(fleet, "logs", "a1", "--since", str(seqs[-1]))
    assert since.returncode == 0
    assert since.stdout.split(" ", 1)[0] == str(seqs[-1])
    missing = operator(fleet, "logs", "zz", "--ack-timeout", "1")
    assert missing.returncode == 1
    _one_line_error(missing, "zz")

    # stderr to a file: a pipe nobody reads while stdout is being read could fill and block it.
    with (
        tempfile.TemporaryFile("w+") as errors,
        subprocess.Popen(
            [sys.executable, "-m", "zenfleet", "operator", "logs", "a1", "--tail", *fleet.bus],
            stdout=subprocess.PIPE,
            stderr=errors,
            text=True,
            cwd=REPO,
            env={**os.environ, "PYTHONFAULTHANDLER": "1"},
        ) as tail,
    ):

        def stderr_text() -> str:
            errors.seek(0)
            return errors.read()

        try:
            assert tail.stdout is not None
            seen: list[int] = []
            deadline = time.monotonic() + 60
            while len(seen) < len(seqs) + 5 and time.monotonic() < deadline:
                seen.append(int(tail.stdout.readline().split(" ", 1)[0]))
            assert seen == list(range(seen[0], seen[0] + len(seen)))
            assert seen[-1] > seqs[-1]  # records logged after the first fetch arrived too
            tail.send_signal(signal.SIGINT)
            # Keep draining its output: a full pipe would block the printing process.
            try:
                tail.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                tail.send_signal(signal.SIGABRT)  # faulthandler prints where it is stuck
                tail.communicate(timeout=10)
                pytest.fail(f"logs --tail did not stop on SIGINT; its threads:\n{stderr_text()}")
            assert tail.returncode == 0, stderr_text()
        finally:
            if tail.poll() is None:
                tail.kill()


def test_an_alive_agent_that_stops_publishing_is_shown_silent(fleet: Fleet) -> None:
    start_fleet(fleet, ())
    agent = start_agent(fleet, "a1")
    wait_alive(fleet, ("a1",))
    healthy = _json(operator(fleet, "fleet", "--json"))
    assert isinstance(healthy, list) and [a["silent"] for a in healthy] == [False]
    agent.process.send_signal(signal.SIGSTOP)  # a wedged loop: its token stays, its state stops
    try:
        frozen = _json(operator(fleet, "fleet", "--json"))
        assert isinstance(frozen, list) and [(a["id"], a["silent"]) for a in frozen] == [
            ("a1", True)
        ]
        human = operator(fleet, "fleet")
        assert human.returncode == 0 and "(silent" in human.stdout, human.stdout
    finally:
        agent.process.send_signal(signal.SIGCONT)
    again = _json(operator(fleet, "fleet", "--json"))
    assert isinstance(again, list) and [a["silent"] for a in again] == [False]
