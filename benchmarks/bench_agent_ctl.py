"""Command acks and log retrieval over real processes on loopback.

Run: ``.venv/bin/python benchmarks/bench_agent_ctl.py``. Starts a router, the default world
(20 Hz) and three agents, then measures side by side in one run:

* the ack round trip of one ``@ctl/set`` to one agent (answered from the agent's main loop,
  which wakes for each command, each sensor packet and each heartbeat);
* one broadcast ``@ctl/set`` to ``agent/*`` until all three acks are in;
* the same single command with the world stopped (no sensor packets to wake the loop);
* one ``@log`` query of 5000 records (chunked replies) — a retrieval that runs on its own
  thread and does not hold the control loop.
"""

from __future__ import annotations

import socket
import statistics
import sys
import tempfile
import time
import uuid
from pathlib import Path

import msgpack
import zenoh

from zenfleet.children import ChildGroup
from zenfleet_protocol import keys
from zenfleet_protocol.bus import BusOptions, open_session
from zenfleet_protocol.messages import CommandReply, LogChunk

AGENTS = ("a1", "a2", "a3")
ROUNDS = 100


def _port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _get(session: zenoh.Session, selector: str, payload: bytes = b"") -> list[zenoh.Reply]:
    return list(
        session.get(
            selector,
            payload=payload,
            target=zenoh.QueryTarget.ALL,
            consolidation=zenoh.ConsolidationMode.NONE,
            timeout=10.0,
        )
    )


def _wait_for(what: str, check: object, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if check():  # type: ignore[operator]
            return
        time.sleep(0.1)
    sys.exit(f"timed out waiting for {what}")


def _timed(session: zenoh.Session, selector: str, payload: bytes, replies: int) -> list[float]:
    out = []
    for _ in range(ROUNDS):
        start = time.perf_counter()
        got = _get(session, selector, payload)
        out.append(time.perf_counter() - start)
        assert len(got) == replies and all(
            CommandReply.decode(r.ok.payload.to_bytes()).ok for r in got
        )
    return out


def main() -> None:
    port, namespace = _port(), f"bench-{uuid.uuid4().hex[:8]}"
    endpoint = f"tcp/127.0.0.1:{port}"
    bus = ["--connect", endpoint, "--namespace", namespace]
    with tempfile.TemporaryDirectory() as tmp, ChildGroup(log_dir=Path(tmp)).running() as group:
        group.start("router", ["router", "--listen", endpoint])
        _wait_for("the router", lambda: socket.socket().connect_ex(("127.0.0.1", port)) == 0)
        with open_session(BusOptions(connect=(endpoint,), namespace=namespace)) as session:
            world = group.start("world", ["world", "--scenario", "default", *bus])
            for agent_id in AGENTS:
                group.start(
                    f"agent-{agent_id}", ["agent", "--id", agent_id, "--log-every", "1", *bus]
                )
            set_cmd = msgpack.packb({"name": "speed_scale", "value": 1.0})
            _wait_for(
                "three agents",
                lambda: len(_get(session, keys.agent_ctl("*", "set"), set_cmd)) == 3,
            )
            one = _timed(session, keys.agent_ctl("a1", "set"), set_cmd, 1)
            broadcast = _timed(session, keys.agent_ctl("*", "set"), set_cmd, 3)
            _wait_for(
                "5000 records",
                lambda: _log_count(session, 5000) >= 5000,
                timeout_s=600,
            )
            fetch = []
            for _ in range(10):
                start = time.perf_counter()
                n = _log_count(session, 5000)
                fetch.append(time.perf_counter() - start)
                assert n == 5000
            world.process.terminate()
            world.process.wait()
            time.sleep(1.0)  # let the agents notice (sensor timeout 0.5 s)
            idle = _timed(session, keys.agent_ctl("a1", "set"), set_cmd, 1)
    print(f"{'measurement':<52} {'median':>9} {'p90':>9}")
    for name, samples in [
        ("ack, one agent, world at 20 Hz", one),
        ("ack, broadcast to 3 agents, world at 20 Hz", broadcast),
        ("ack, one agent, no world (heartbeat wake-ups)", idle),
        ("@log query of 5000 records (20 chunks)", fetch),
    ]:
        p90 = statistics.quantiles(samples, n=10)[8]
        print(f"{name:<52} {statistics.median(samples) * 1e3:>6.1f} ms {p90 * 1e3:>6.1f} ms")


def _log_count(session: zenoh.Session, limit: int) -> int:
    replies = _get(session, f"{keys.agent_log('a1')}?since=0;limit={limit}")
    return sum(len(LogChunk.decode(r.ok.payload.to_bytes()).records) for r in replies)


if __name__ == "__main__":
    main()
