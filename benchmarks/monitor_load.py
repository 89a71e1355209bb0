"""Does ``zenfleet monitor`` keep up with a big fleet? Lag and CPU, side by side in one run.

    .venv/bin/python benchmarks/monitor_load.py [--seconds 20] [--rate 20] [--agents 10,100]

For each variant this starts a real router, a real ``zenfleet monitor`` process and a load
generator process (this file with ``--generate``) that plays the world: it holds the world's
liveliness token, answers ``world/info`` (N slots, two obstacles) and publishes ``world/state``
plus N agent states every tick at the given rate. Ticks are stamped with CLOCK_MONOTONIC
(system-wide on Linux) when published; the monitor's ``--stats`` file has the time each tick
was logged, so lag = logged − published. CPU is the monitor process's user+system time over
the generator's run, from psutil. Results are printed as a Markdown table.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import psutil

PYTHON = sys.executable


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


# -- the generator (a separate process) ---------------------------------------------------------


def generate(args: argparse.Namespace) -> int:
    import zenoh

    from zenfleet_protocol import keys
    from zenfleet_protocol.bus import BusOptions, open_session
    from zenfleet_protocol.messages import (
        AgentState,
        Arbitration,
        BodyInfo,
        Enables,
        SensorLayout,
        SlotInfo,
        WorldInfo,
        WorldState,
    )

    ids = [f"b{i:03d}" for i in range(args.agents)]
    slot = SlotInfo(
        start=(1.0, 1.0, 0.0),
        goal=(19.0, 19.0),
        enable=Enables(),
        body=BodyInfo(radius=0.2, wheel_base=0.3, max_wheel_speed=0.5),
        sensors=SensorLayout(
            angles=tuple(2 * math.pi * k / 16 for k in range(16)), range=2.0, fov=0.35
        ),
    )
    dt = 1.0 / args.rate
    info = WorldInfo(
        name="monitor-load",
        size=(20.0, 20.0),
        dt=dt,
        mode="realtime",
        obstacles=(
            {"type": "circle", "center": [10.0, 10.0], "radius": 1.0},
            {"type": "segment", "start": [5.0, 0.0], "end": [5.0, 6.0]},
        ),
        agents=dict.fromkeys(ids, slot),
    ).encode()
    options = BusOptions(connect=(args.connect,), namespace=args.namespace)
    published: list[tuple[int, float]] = []
    with open_session(options) as session:
        queryable = session.declare_queryable(keys.WORLD_INFO)
        world_pub = session.declare_publisher(
            keys.WORLD_STATE, congestion_control=zenoh.CongestionControl.DROP
        )
        state_pubs = [session.declare_publisher(keys.agent_state(a)) for a in ids]
        token = session.liveliness().declare_token(keys.ALIVE_WORLD)
        # Agents on circles around the arena's centre, each at its own phase.
        phase = [2 * math.pi * i / len(ids) for i in range(len(ids))]
        ticks = int(args.seconds * args.rate)
        start = time.monotonic() + 1.0  # give the monitor's info query a moment
        try:
            while time.monotonic() < start:
                if (query := queryable.try_recv()) is not None:
                    query.reply(keys.WORLD_INFO, info)
                time.sleep(0.01)
            for tick in range(ticks):
                while (query := queryable.try_recv()) is not None:
                    query.reply(keys.WORLD_INFO, info)
                t = tick * dt
                poses = {}
                for i, agent_id in enumerate(ids):
                    angle = phase[i] + 0.2 * t
                    r = 3.0 + 6.0 * (i % 7) / 7
                    poses[agent_id] = (
                        10.0 + r * math.cos(angle),
                        10.0 + r * math.sin(angle),
                        angle + math.pi / 2,
                    )
                now = time.monotonic()
                world_pub.put(WorldState(tick=tick, t=t, agents=poses).encode())
                for i, agent_id in enumerate(ids):
                    a = 0.5 + 0.5 * math.sin(t + i)
                    state = AgentState(
                        tick=tick,
                        t=t,
                        id=agent_id,
                        pose=poses[agent_id],
                        status="driving",
                        goal=(19.0, 19.0),
                        enables=Enables(),
                        arb=Arbitration(
                            A=a, B=1.0 - a, dphi_oa=0.1, dphi_dtg=-0.1, phi_ref=0.2, v_ref=0.4
                        ),
                        wheels_ref=(0.42, 0.38),
                        controller="load",
                    )
                    state_pubs[i].put(state.encode())
                published.append((tick, now))
                delay = start + (tick + 1) * dt - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
        finally:
            token.undeclare()
            queryable.undeclare()
            world_pub.undeclare()
            for pub in state_pubs:
                pub.undeclare()
    Path(args.out).write_text(json.dumps({"published": published}))
    return 0


# -- the driver ---------------------------------------------------------------------------------


def _wait_line(log: Path, pattern: str, timeout_s: float) -> re.Match[str]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for line in reversed(log.read_text(errors="replace").splitlines()):
            if m := re.search(pattern, line):
                return m
        time.sleep(0.1)
    raise RuntimeError(f"{log}: no line matching {pattern!r} within {timeout_s:.0f} s")


def _percentile(values: list[float], q: float) -> float:
    if not values:
        return math.nan
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def run_variant(
    agents: int, *, seconds: float, rate: float, serve: bool, work: Path
) -> dict[str, Any]:
    port = _free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    namespace = f"bench-{os.getpid()}-{agents}-{int(serve)}"
    bus = ["--connect", endpoint, "--namespace", namespace]
    name = f"{agents}{'-serve' if serve else ''}"
    rrd, stats, gen_out = work / f"{name}.rrd", work / f"{name}.json", work / f"{name}-gen.json"
    logs = {k: work / f"{name}-{k}.log" for k in ("router", "monitor", "generator")}
    children: list[subprocess.Popen[bytes]] = []

    def start(args: list[str], log: Path) -> subprocess.Popen[bytes]:
        with log.open("wb") as out:
            child = subprocess.Popen(
                args, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL
            )
        children.append(child)
        return child

    try:
        start([PYTHON, "-m", "zenfleet", "router", "--listen", endpoint], logs["router"])
        _wait_line(logs["router"], "listening", 30)
        monitor_args = [
            PYTHON, "-m", "zenfleet", "monitor", *bus, "--save", str(rrd), "--stats", str(stats),
            "--status-every", "0.5",
        ]  # fmt: skip
        if serve:
            monitor_args += ["--serve", "--grpc-port", str(_free_port())]
            monitor_args += ["--web-port", str(_free_port())]
        monitor = start(monitor_args, logs["monitor"])
        _wait_line(logs["monitor"], "following the fleet", 60)
        proc = psutil.Process(monitor.pid)
        cpu0, wall0 = proc.cpu_times(), time.monotonic()
        generator = start(
            [
                PYTHON, __file__, "--generate", "--connect", endpoint, "--namespace", namespace,
                "--agents", str(agents), "--rate", str(rate), "--seconds", str(seconds),
                "--out", str(gen_out),
            ],
            logs["generator"],
        )  # fmt: skip
        generator.wait(timeout=seconds + 120)
        published = json.loads(gen_out.read_text())["published"]
        # Let the monitor log what is still queued, then read its CPU time.
        want = len(published)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            m = _wait_line(logs["monitor"], r"logged (\d+) world ticks", 10)
            if int(m.group(1)) >= want:
                break
            time.sleep(0.2)
        cpu1, wall1 = proc.cpu_times(), time.monotonic()
        monitor.send_signal(signal.SIGTERM)
        monitor.wait(timeout=60)
    finally:
        for child in reversed(children):
            if child.poll() is None:
                child.send_signal(signal.SIGTERM)
                with contextlib.suppress(subprocess.TimeoutExpired):
                    child.wait(timeout=10)
            if child.poll() is None:
                child.kill()
                child.wait()
    counters = json.loads(stats.read_text())
    sent = dict(published)
    world_lag = [
        logged - sent[tick] for tick, _arr, logged in counters["world_ticks"] if tick in sent
    ]
    series_lag = [done - sent[tick] for tick, done in counters["series_ticks"] if tick in sent]
    cpu_s = (cpu1.user + cpu1.system) - (cpu0.user + cpu0.system)
    return {
        "variant": f"{agents} agents @ {rate:g} Hz" + (", save + serve" if serve else ", save"),
        "ticks_published": len(published),
        "world_ticks_logged": counters["logged"].get("world_state", 0),
        "series_rows_logged": counters["logged"].get("series_row", 0),
        "agent_states": counters["received"].get("agent_state", 0),
        "late_states": counters["late_agent_states"],
        "dropped_in_queue": sum(counters["dropped_in_queue"].values()),
        "world_lag_ms_p50": 1000 * _percentile(world_lag, 0.5),
        "world_lag_ms_p99": 1000 * _percentile(world_lag, 0.99),
        "world_lag_ms_max": 1000 * max(world_lag, default=math.nan),
        "series_lag_ms_p50": 1000 * _percentile(series_lag, 0.5),
        "series_lag_ms_p99": 1000 * _percentile(series_lag, 0.99),
        "cpu_percent": 100 * cpu_s / (wall1 - wall0),
        "rrd_mib": rrd.stat().st_size / 2**20,
        "load_avg": os.getloadavg()[0],
        "mean_world_lag_ms": 1000 * statistics.fmean(world_lag) if world_lag else math.nan,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generate", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--connect", help=argparse.SUPPRESS)
    parser.add_argument("--namespace", help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    parser.add_argument("--agents", default="10,100", help="comma-separated fleet sizes")
    parser.add_argument("--rate", type=float, default=20.0, help="ticks per second")
    parser.add_argument("--seconds", type=float, default=20.0, help="length of each run")
    parser.add_argument("--no-serve", action="store_true", help="skip the save + serve variant")
    parser.add_argument("--json", type=Path, help="also write the results here")
    args = parser.parse_args(argv)
    if args.generate:
        args.agents = int(args.agents)
        return generate(args)
    sizes = [int(x) for x in args.agents.split(",")]
    variants = [(n, False) for n in sizes]
    if not args.no_serve:
        variants.append((max(sizes), True))
    results = []
    with tempfile.TemporaryDirectory(prefix="zenfleet-monitor-bench-") as tmp:
        for agents, serve in variants:
            print(f"running {agents} agents{' with serve' if serve else ''} …", flush=True)
            results.append(
                run_variant(
                    agents, seconds=args.seconds, rate=args.rate, serve=serve, work=Path(tmp)
                )
            )
    header = (
        "| variant | ticks logged / sent | controller rows | lag p50 / p99 / max (map) "
        "| lag p50 / p99 (series) | monitor CPU | .rrd |"
    )
    print(header)
    print("|---|---|---|---|---|---|---|")
    for r in results:
        print(
            f"| {r['variant']} | {r['world_ticks_logged']} / {r['ticks_published']} "
            f"| {r['series_rows_logged']} | {r['world_lag_ms_p50']:.1f} / "
            f"{r['world_lag_ms_p99']:.1f} / {r['world_lag_ms_max']:.0f} ms "
            f"| {r['series_lag_ms_p50']:.0f} / {r['series_lag_ms_p99']:.0f} ms "
            f"| {r['cpu_percent']:.0f} % | {r['rrd_mib']:.1f} MiB |"
        )
    print(f"load average at the end: {results[-1]['load_avg']:.1f}")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
