"""Garbage on the bus never crashes the operator: it is counted and reported, never fatal."""

from __future__ import annotations

import random
import time

import pytest
import zenoh

from fleet_harness import Fleet
from operator_harness import client_of, operator
from zenfleet_operator.client import ClientError
from zenfleet_protocol import keys

pytestmark = pytest.mark.integration


def _garbage(rng: random.Random) -> bytes:
    kind = rng.randrange(4)
    if kind == 0:
        return rng.randbytes(rng.randrange(0, 64))
    if kind == 1:
        return b"\x81\xa1v\x01"  # a msgpack map {v: 1} with nothing else
    if kind == 2:
        return b'{"ok": true, "id": "x1"}'  # JSON, and not msgpack
    return b"\x93\x01\x02\x03"  # a msgpack list


def test_garbage_states_events_and_replies_are_counted_not_fatal(fleet: Fleet) -> None:
    fleet.start_router()
    probe = fleet.open_probe()
    session = probe.session
    rng = random.Random(7)

    def answer(query: zenoh.Query) -> None:
        query.reply(str(query.key_expr), _garbage(rng))

    handles = [
        session.liveliness().declare_token(keys.alive_agent("x1")),
        session.declare_queryable(keys.agent_ctl_queryable("x1"), answer),
        session.declare_queryable(keys.agent_log("x1"), answer),
    ]
    try:
        with client_of(fleet) as client:
            assert client.alive_ids(timeout_s=10) == ("x1",)
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and (
                client.rejected["state"] < 20 or client.rejected["event"] < 20
            ):
                for _ in range(20):
                    session.put(keys.agent_state("x1"), _garbage(rng))
                    session.put(keys.agent_events("x1"), _garbage(rng))
                session.put("zenfleet/agent/bad id!/state", b"x")  # not even a valid key
                client.wait(0.1)
                client.poll()
            assert client.rejected["state"] >= 20 and client.rejected["event"] >= 20
            assert client.view.agents["x1"].state is None  # nothing bad got in

            result = client.command("x1", "stop", timeout_s=2)
            (ack,) = result.acks
            assert not result.ok and ack.replied and ack.error is not None
            assert ack.error.startswith("unreadable reply: reply")
            with pytest.raises(ClientError, match="unreadable log chunk"):
                client.fetch_log("x1", since=0)

        proc = operator(fleet, "stop", "x1", "--json")
        assert proc.returncode == 1
        assert "unreadable reply" in proc.stdout and "Traceback" not in proc.stderr
        logs = operator(fleet, "logs", "x1")
        assert logs.returncode == 1 and "unreadable log chunk" in logs.stderr
    finally:
        for handle in handles:
            handle.undeclare()  # type: ignore[attr-defined]
