"""The floor a fleet is measured against: plain zenoh-python processes doing what the fleet's
loop does, and nothing else.

- ``python benchmarks/raw_loop.py world --connect EP --agents N --rate HZ`` publishes a
  sensor-sized msgpack packet to each of N agents every tick (``floor/agent/<i>/sensors``) and
  takes their wheel commands, as the world does;
- ``python benchmarks/raw_loop.py echo --connect EP --id i`` is one agent: its main thread
  reads its sensor channel itself (no Python thread woken per sample), decodes the packet, and
  answers with a state-sized message and a wheel command for the packet's tick.

``benchmarks/fleet_scale.py`` runs them on a zenfleet router at the same N, in the same run as
the fleet, and measures both the same way.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from collections.abc import Sequence

import msgpack
import zenoh

ROOT = "floor"


def _session(connect: str) -> zenoh.Session:
    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("connect/endpoints", json.dumps([connect]))
    return zenoh.open(config)


def sensors_key(agent: int) -> str:
    return f"{ROOT}/agent/{agent}/sensors"


def wheels_key(agent: int) -> str:
    return f"{ROOT}/agent/{agent}/wheels"


def _packet(tick: int) -> bytes:
    """About the size of a 16-sensor SensorPacket."""
    return msgpack.packb(
        {
            "v": 1,
            "tick": tick,
            "t": tick * 0.05,
            "pose": [1.0, 2.0, 0.3],
            "wheels": [0.3, 0.3],
            "ranges": [2.0] * 10 + [1.0] * 6,
            "contact": False,
            "fields": {},
        }
    )


def run_world(connect: str, agents: int, rate_hz: float) -> int:
    with _session(connect) as session:
        pubs = [session.declare_publisher(sensors_key(i)) for i in range(agents)]
        answers = session.declare_subscriber(
            f"{ROOT}/agent/*/wheels", zenoh.handlers.RingChannel(max(1024, 8 * agents))
        )
        period = 1.0 / rate_hz
        due = time.monotonic()
        tick = 0
        while True:
            payload = _packet(tick)
            for pub in pubs:
                pub.put(payload)
            due += period
            time.sleep(max(0.0, due - time.monotonic()))
            while answers.handler.try_recv() is not None:
                pass
            tick += 1
    return 0


def run_echo(connect: str, agent: int) -> int:
    with _session(connect) as session:
        sub = session.declare_subscriber(sensors_key(agent), zenoh.handlers.RingChannel(8))
        state_pub = session.declare_publisher(f"{ROOT}/agent/{agent}/state")
        wheels_pub = session.declare_publisher(wheels_key(agent))
        handler = sub.handler
        while True:
            sample = handler.recv()
            packet = msgpack.unpackb(sample.payload.to_bytes())
            tick = packet["tick"]
            state = {
                "v": 1,
                "tick": tick,
                "t": packet["t"],
                "id": str(agent),
                "pose": packet["pose"],
                "status": "driving",
                "goal": [5.0, 5.0],
                "enables": {"drive": True, "dtg": True, "oa": True},
                "arb": {"A": 0.1, "B": 0.9, "dphi_oa": 0.0, "dphi_dtg": 0.1, "phi_ref": 0.2},
                "wheels_ref": [0.3, 0.3],
                "controller": "floor",
            }
            state_pub.put(msgpack.packb(state))
            wheels_pub.put(msgpack.packb({"v": 1, "tick": tick, "wheels": [0.3, 0.3]}))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("role", choices=("world", "echo"))
    parser.add_argument("--connect", required=True)
    parser.add_argument("--agents", type=int, default=1)
    parser.add_argument("--rate", type=float, default=20.0)
    parser.add_argument("--id", type=int, default=0)
    args = parser.parse_args(argv)
    # The echo loop blocks in Zenoh's recv, where a Python handler never runs: SIGINT ends the
    # process at once, as a client of the floor has nothing to save.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    try:
        if args.role == "world":
            return run_world(args.connect, args.agents, args.rate)
        return run_echo(args.connect, args.id)
    except KeyboardInterrupt:
        return 0


if __name__ == "__main__":
    sys.exit(main())
