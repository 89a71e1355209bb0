"""How far a fleet scales on this machine: ``zenfleet up`` with N random agents, measured from
outside, side by side with the raw-Zenoh floor at the same N in the same run.

    .venv/bin/python benchmarks/fleet_scale.py --realtime 10,25,50,100 --lockstep 10,25,50,100 \\
        --json benchmarks/results/fleet_scale.json --figures docs/figures

Per N (one ``[[groups]] pattern = "random"``, arena side 2.6·√N m, dt 1/rate s, the default
controller, ``--rerun off``), once every agent is driving, over ``--window`` seconds:

- realtime: ticks per second and the real-time factor, late ticks and commands not fresh (the
  world's own counts, from its status at the start and the end of the window), the tick gaps
  (world states as received), the sensors→wheels loop latency of ten sampled agents (the
  first sensor packet of a tick to the wheel command answering it, both as received here),
  CPU (from /proc) and RSS of every process by role, and the near states each sampled agent
  heard per tick (its state's ``comm``);
- the floor (realtime only): ``benchmarks/raw_loop.py``'s world-like publisher and N echo
  clients on a zenfleet router, measured the same way;
- lockstep: ticks per second and CPU per agent tick.

``--realtime`` takes sizes and, after ``@``, a tick rate (``100,200@10``: 100 agents at the
default ``--rate``, 200 at 10 Hz). Sizes at one rate run in order, and stop at the first that
breaks (real-time factor under ``--breaks-under``, default 0.5): the larger ones are reported
as not run.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import msgpack
import zenoh

from zenfleet_protocol import keys
from zenfleet_protocol.bus import BusOptions, open_session
from zenfleet_protocol.messages import AgentState, CommandReply

REPO = Path(__file__).resolve().parents[1]
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
SAMPLED = 10
WARMUP_TICKS = 60


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def scenario_text(n: int, seed: int, dt_s: float = 0.05) -> str:
    side = round(2.6 * math.sqrt(n), 2)
    return (
        f'name = "scale-{n}"\nseed = {seed}\n[world]\nsize = [{side}, {side}]\ndt = {dt_s:g}\n'
        f'duration = 3600.0\n[[groups]]\npattern = "random"\ncount = {n}\nprefix = "r"\n'
    )


# ---- processes ------------------------------------------------------------------------------


def _stat(pid: int) -> list[str]:
    text = Path(f"/proc/{pid}/stat").read_text()
    return text[text.rindex(")") + 2 :].split()


def cpu_s(pid: int) -> float:
    fields = _stat(pid)
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return 0.0


def descendants(root: int) -> list[int]:
    parents: dict[int, list[int]] = defaultdict(list)
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                parents[int(_stat(int(entry.name))[1])].append(int(entry.name))
            except (OSError, ValueError, IndexError):
                continue
    found, todo = [], [root]
    while todo:
        pid = todo.pop()
        found.append(pid)
        todo.extend(parents.get(pid, ()))
    return found


def role(pid: int) -> str:
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
    except OSError:
        return "gone"
    for name in ("router", "world", "agent", "monitor", "up", "echo"):
        if name in argv:
            return "launcher" if name == "up" else name
    return "other"


@dataclass
class Usage:
    """CPU seconds and RSS by process role over a window."""

    cpu_s: dict[str, list[float]] = field(default_factory=dict)
    rss_mb: dict[str, list[float]] = field(default_factory=dict)

    @classmethod
    def measure(cls, pids: Sequence[int], run: Callable[[], float]) -> tuple[Usage, float]:
        """CPU of ``pids`` while ``run()`` (which returns the wall seconds it measured) runs."""
        before = {pid: cpu_s(pid) for pid in pids}
        wall = run()
        usage = cls()
        for pid in pids:
            try:
                used, rss = cpu_s(pid) - before[pid], rss_mb(pid)
            except OSError:
                continue
            usage.cpu_s.setdefault(role(pid), []).append(used)
            usage.rss_mb.setdefault(role(pid), []).append(rss)
        return usage, wall


# ---- observing ------------------------------------------------------------------------------


@dataclass
class Observer:
    """What this process hears of a run: world states (arrival time, tick), and for sampled
    agents the arrival of each tick's first sensor packet and of its answer."""

    ticks: list[tuple[float, int]] = field(default_factory=list)
    sensed: dict[tuple[str, int], float] = field(default_factory=dict)
    latencies: list[float] = field(default_factory=list)
    heard: list[int] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    recording: bool = False

    def on_tick(self, tick: int) -> None:
        with self.lock:
            self.ticks.append((time.monotonic(), tick))

    def on_sensed(self, agent: str, tick: int) -> None:
        with self.lock:
            self.sensed.setdefault((agent, tick), time.monotonic())

    def on_answer(self, agent: str, tick: int) -> None:
        now = time.monotonic()
        with self.lock:
            sent = self.sensed.pop((agent, tick), None)
            if sent is not None and self.recording:
                self.latencies.append(now - sent)


def _tick_of(payload: bytes) -> int | None:
    try:
        data = msgpack.unpackb(payload)
    except Exception:
        return None
    tick = data.get("tick") if isinstance(data, dict) else None
    return tick if isinstance(tick, int) else None


def _watch_fleet(session: zenoh.Session, observer: Observer, sample: Sequence[str]) -> list[Any]:
    def world(s: zenoh.Sample) -> None:
        tick = _tick_of(s.payload.to_bytes())
        if tick is not None:
            observer.on_tick(tick)

    def state(s: zenoh.Sample) -> None:
        if observer.recording:
            st = AgentState.decode(s.payload.to_bytes())
            if st.comm is not None and st.status == "driving":
                observer.heard.append(st.comm.heard)

    subs: list[Any] = [session.declare_subscriber(keys.WORLD_STATE, world)]
    for agent in sample:
        subs += _watch_loop(
            session, observer, agent, keys.agent_sensors(agent), keys.agent_wheels(agent)
        )
        subs.append(session.declare_subscriber(keys.agent_state(agent), state))
    return subs


def _watch_loop(
    session: zenoh.Session, observer: Observer, agent: str, sensors: str, wheels: str
) -> list[Any]:
    def sensed(s: zenoh.Sample) -> None:
        tick = _tick_of(s.payload.to_bytes())
        if tick is not None:
            observer.on_sensed(agent, tick)

    def answered(s: zenoh.Sample) -> None:
        tick = _tick_of(s.payload.to_bytes())
        if tick is not None:
            observer.on_answer(agent, tick)

    return [
        session.declare_subscriber(sensors, sensed),
        session.declare_subscriber(wheels, answered),
    ]


def _quantile(values: Sequence[float], q: float) -> float | None:
    if not values:
        return None
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def _wait(predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out after {timeout_s:.0f} s waiting for {what}")
        time.sleep(0.1)  # polling the observer, which fills from Zenoh's threads


# ---- runs -----------------------------------------------------------------------------------


@dataclass
class Result:
    n: int
    mode: str
    rate_hz: float
    window_s: float
    ticks_per_s: float
    rtf: float
    late_pct: float | None = None
    fresh_pct: float | None = None
    gap_p50_ms: float | None = None
    gap_p99_ms: float | None = None
    latency_p50_ms: float | None = None
    latency_p99_ms: float | None = None
    heard_per_tick: float | None = None
    cpu_pct: dict[str, float] = field(default_factory=dict)
    cpu_ms_per_agent_tick: float | None = None
    rss_mb: dict[str, float] = field(default_factory=dict)
    floor: dict[str, Any] | None = None


def _status(session: zenoh.Session) -> dict[str, Any]:
    for reply in session.get(keys.world_ctl("status"), timeout=5.0):
        if reply.ok is not None:
            return CommandReply.decode(reply.ok.payload.to_bytes()).data
    raise RuntimeError("the world did not answer status")


def _gaps_ms(ticks: Sequence[tuple[float, int]]) -> list[float]:
    return [1e3 * (b[0] - a[0]) for a, b in itertools.pairwise(ticks) if b[1] > a[1]]


@contextmanager
def _up(
    n: int, *, lockstep: bool, rate_hz: float, seed: int, work: Path
) -> Iterator[tuple[str, str, int]]:
    """``zenfleet up`` of N agents; yields (endpoint, namespace, up's pid)."""
    scenario = work / f"scale-{n}.toml"
    # A world at 10 Hz steps 0.1 s a tick: real time, a coarser step.
    scenario.write_text(scenario_text(n, seed, 0.05 if lockstep else 1.0 / rate_hz))
    endpoint, namespace = f"tcp/127.0.0.1:{free_port()}", f"scale-{uuid.uuid4().hex[:8]}"
    command = [sys.executable, "-m", "zenfleet", "up", "--scenario", str(scenario)]
    command += ["--rerun", "off", "--no-progress", "--out", str(work / f"out-{n}")]
    command += ["--listen", endpoint, "--namespace", namespace]
    command += ["--lockstep"] if lockstep else []
    with open(work / f"up-{n}.log", "w") as log:
        up = subprocess.Popen(command, cwd=REPO, stdout=log, stderr=subprocess.STDOUT)
        try:
            yield endpoint, namespace, up.pid
        finally:
            up.send_signal(signal.SIGINT)
            try:
                up.wait(timeout=120)
            except subprocess.TimeoutExpired:
                up.kill()
                up.wait()


def fleet(
    n: int, *, lockstep: bool, rate_hz: float, window_s: float, seed: int, work: Path
) -> Result:
    observer = Observer()
    sample = [f"r{i}" for i in range(1, min(n, SAMPLED) + 1)]
    with _up(n, lockstep=lockstep, rate_hz=rate_hz, seed=seed, work=work) as (endpoint, ns, pid):
        _wait(lambda: _router_up(endpoint), 60, "the router")
        with open_session(BusOptions(connect=(endpoint,), namespace=ns)) as session:
            subs = _watch_fleet(session, observer, sample)
            start_timeout = 60 + 0.6 * n
            _wait(
                lambda: bool(observer.ticks) and observer.ticks[-1][1] >= WARMUP_TICKS,
                start_timeout,
                "the fleet to drive",
            )
            pids = [
                p for p in descendants(pid) if role(p) in ("router", "world", "agent", "launcher")
            ]
            before = _status(session)
            first = len(observer.ticks)
            observer.recording = True

            def window() -> float:
                t0 = time.monotonic()
                time.sleep(window_s)  # the measurement window itself
                return time.monotonic() - t0

            usage, wall = Usage.measure(pids, window)
            observer.recording = False
            after = _status(session)
            for sub in subs:
                sub.undeclare()
    ticks = observer.ticks[first:]
    advanced = after["ticks"] - before["ticks"]
    result = Result(
        n=n,
        mode="lockstep" if lockstep else "realtime",
        rate_hz=rate_hz,
        window_s=wall,
        ticks_per_s=advanced / wall,
        rtf=advanced * (0.05 if lockstep else 1.0 / rate_hz) / wall,
    )
    if not lockstep:
        late = after["late_ticks"] - before["late_ticks"]
        fresh = after["fresh_commands"] - before["fresh_commands"]
        driven = fresh + sum(after[k] - before[k] for k in ("stale_commands", "missing_commands"))
        gaps = _gaps_ms(ticks)
        result.late_pct = 100.0 * late / advanced if advanced else None
        result.fresh_pct = 100.0 * fresh / driven if driven else None
        result.gap_p50_ms, result.gap_p99_ms = _quantile(gaps, 0.5), _quantile(gaps, 0.99)
        lat = [1e3 * x for x in observer.latencies]
        result.latency_p50_ms, result.latency_p99_ms = _quantile(lat, 0.5), _quantile(lat, 0.99)
    result.heard_per_tick = statistics.fmean(observer.heard) if observer.heard else None
    _fill_usage(result, usage, wall, advanced, n)
    return result


def _router_up(endpoint: str) -> bool:
    host, _, port = endpoint.removeprefix("tcp/").rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=0.2):
            return True
    except OSError:
        return False


def _fill_usage(result: Result, usage: Usage, wall: float, ticks: int, n: int) -> None:
    for name, used in usage.cpu_s.items():
        result.cpu_pct[name] = 100.0 * statistics.fmean(used) / wall
        if name in ("agent", "echo"):
            result.cpu_pct[f"{name}_max"] = 100.0 * max(used) / wall
            if ticks:
                result.cpu_ms_per_agent_tick = 1e3 * statistics.fmean(used) / ticks
    for name, rss in usage.rss_mb.items():
        result.rss_mb[name] = statistics.fmean(rss)
        result.rss_mb[f"{name}_max"] = max(rss)


def _stop_all(children: Sequence[subprocess.Popen[bytes]], timeout_s: float = 20.0) -> None:
    """SIGINT to all at once, one deadline for all, SIGKILL for what is left."""
    for child in children:
        child.send_signal(signal.SIGINT)
    deadline = time.monotonic() + timeout_s
    for child in children:
        try:
            child.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()


def raw_floor(n: int, *, rate_hz: float, window_s: float, work: Path) -> dict[str, Any]:
    """benchmarks/raw_loop.py at N, on a zenfleet router, measured as :func:`fleet` is."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    script = str(REPO / "benchmarks" / "raw_loop.py")
    children: list[subprocess.Popen[bytes]] = []
    log = open(work / f"floor-{n}.log", "wb")  # noqa: SIM115 - closed below with the children
    try:
        children.append(
            subprocess.Popen(
                [sys.executable, "-m", "zenfleet", "router", "--listen", endpoint],
                cwd=REPO,
                stdout=log,
                stderr=log,
            )
        )
        _wait(lambda: _router_up(endpoint), 30, "the floor's router")
        for i in range(n):
            children.append(
                subprocess.Popen(
                    [sys.executable, script, "echo", "--connect", endpoint, "--id", str(i)],
                    stdout=log,
                    stderr=log,
                )
            )
        time.sleep(2.0 + 0.05 * n)  # the clients' imports and sessions: the floor has no handshake
        children.append(
            subprocess.Popen(
                [
                    sys.executable,
                    script,
                    "world",
                    "--connect",
                    endpoint,
                    "--agents",
                    str(n),
                    "--rate",
                    str(rate_hz),
                ],
                stdout=log,
                stderr=log,
            )
        )
        observer = Observer()
        with open_session(BusOptions(connect=(endpoint,))) as session:
            subs = _watch_loop_floor(session, observer, min(n, SAMPLED))
            _wait(lambda: len(observer.sensed) > 10, 60, "the floor's packets")
            time.sleep(2.0)  # settle
            observer.recording = True
            pids = [c.pid for c in children]
            roles = {children[0].pid: "router", children[-1].pid: "world"}

            def window() -> float:
                t0 = time.monotonic()
                time.sleep(window_s)
                return time.monotonic() - t0

            before = {pid: cpu_s(pid) for pid in pids}
            wall = window()
            observer.recording = False
            cpu = {pid: cpu_s(pid) - before[pid] for pid in pids}
            rss = {pid: rss_mb(pid) for pid in pids}
            for sub in subs:
                sub.undeclare()
    finally:
        _stop_all(children[1:])  # the clients and the world before their router
        _stop_all(children[:1])
        log.close()
    echo = [cpu[p] for p in pids if p not in roles]
    lat = [1e3 * x for x in observer.latencies]
    ticks = rate_hz * wall
    return {
        "latency_p50_ms": _quantile(lat, 0.5),
        "latency_p99_ms": _quantile(lat, 0.99),
        "cpu_pct_echo": 100.0 * statistics.fmean(echo) / wall,
        "cpu_ms_per_echo_tick": 1e3 * statistics.fmean(echo) / ticks,
        "cpu_pct_world": 100.0 * cpu[children[-1].pid] / wall,
        "cpu_pct_router": 100.0 * cpu[children[0].pid] / wall,
        "rss_mb_echo": statistics.fmean(rss[p] for p in pids if p not in roles),
    }


def _watch_loop_floor(session: zenoh.Session, observer: Observer, count: int) -> list[Any]:
    subs: list[Any] = []
    for i in range(count):
        subs += _watch_loop(
            session, observer, str(i), f"floor/agent/{i}/sensors", f"floor/agent/{i}/wheels"
        )
    return subs


# ---- report ---------------------------------------------------------------------------------


def _fmt(value: float | None, spec: str = ".1f") -> str:
    return "–" if value is None else format(value, spec)


COLUMNS = (
    *("N", "mode", "Hz", "ticks/s", "rtf", "late %", "fresh %", "gap p50/p99 ms"),
    *("loop p50/p99 ms", "floor p50/p99 ms", "heard/tick", "CPU/agent %", "ms/agent-tick"),
    *("world %", "router %", "up %", "RSS agent MB"),
)


def _row(r: Result) -> list[str]:
    floor = r.floor or {}
    return [
        *(str(r.n), r.mode, f"{r.rate_hz:g}", f"{r.ticks_per_s:.1f}", f"{r.rtf:.3f}"),
        _fmt(r.late_pct, ".2f"),
        _fmt(r.fresh_pct, ".2f"),
        f"{_fmt(r.gap_p50_ms)}/{_fmt(r.gap_p99_ms)}",
        f"{_fmt(r.latency_p50_ms)}/{_fmt(r.latency_p99_ms)}",
        f"{_fmt(floor.get('latency_p50_ms'))}/{_fmt(floor.get('latency_p99_ms'))}",
        _fmt(r.heard_per_tick),
        _fmt(r.cpu_pct.get("agent"), ".2f"),
        _fmt(r.cpu_ms_per_agent_tick, ".3f"),
        *(_fmt(r.cpu_pct.get(k)) for k in ("world", "router", "launcher")),
        _fmt(r.rss_mb.get("agent")),
    ]


def print_table(results: Sequence[Result]) -> None:
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    for r in results:
        print("| " + " | ".join(_row(r)) + " |", flush=True)


def draw(results: Sequence[Result], folder: Path) -> None:
    """``fleet_scale.png``: real-time factor, loop latency, CPU per agent tick and neighbour
    traffic against N, one line per realtime rate (and lockstep), the floor dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    by_rate: dict[float, list[Result]] = defaultdict(list)
    for r in results:
        if r.mode == "realtime":
            by_rate[r.rate_hz].append(r)
    lockstep = [r for r in results if r.mode == "lockstep"]
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    (rtf_ax, loop_ax), (cpu_ax, heard_ax) = axes
    for rate, runs in sorted(by_rate.items()):
        ns = [r.n for r in runs]
        floor = [r.floor or {} for r in runs]
        tag = f"{rate:g} Hz"
        rtf_ax.plot(ns, [r.rtf for r in runs], "o-", label=f"realtime {tag}")
        loop_ax.plot(ns, [r.latency_p99_ms for r in runs], "o-", label=f"fleet p99 {tag}")
        loop_ax.plot(ns, [f.get("latency_p99_ms") for f in floor], "o--", label=f"raw p99 {tag}")
        cpu_ax.plot(ns, [r.cpu_ms_per_agent_tick for r in runs], "o-", label=f"agent {tag}")
        cpu_ax.plot(
            ns, [f.get("cpu_ms_per_echo_tick") for f in floor], "o--", label=f"raw echo {tag}"
        )
        heard_ax.plot(ns, [r.heard_per_tick for r in runs], "o-", label=tag)
    if lockstep:
        rtf_ax.plot([r.n for r in lockstep], [r.rtf for r in lockstep], "s-", label="lockstep")
        cpu_ax.plot(
            [r.n for r in lockstep],
            [r.cpu_ms_per_agent_tick for r in lockstep],
            "s-",
            label="agent (lockstep)",
        )
    rtf_ax.axhline(1.0, color="grey", lw=0.8)
    rtf_ax.set(xlabel="agents", ylabel="real-time factor", title="simulated s per wall s")
    loop_ax.set(xlabel="agents", ylabel="ms", title="sensors → wheels loop latency, p99")
    cpu_ax.set(xlabel="agents", ylabel="CPU ms per agent tick", title="per-agent cost")
    heard_ax.set(
        xlabel="agents",
        ylabel="near states heard per tick",
        title="neighbour traffic per agent (constant density)",
        ylim=(0, None),
    )
    for ax in (rtf_ax, loop_ax, cpu_ax, heard_ax):
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(folder / "fleet_scale.png", dpi=120)
    plt.close(fig)


def realtime_runs(spec: str, default_hz: float) -> list[tuple[int, float]]:
    """``"10,25,200@10"`` -> ``[(10, default_hz), (25, default_hz), (200, 10.0)]``."""
    runs = []
    for item in spec.split(","):
        if not item.strip():
            continue
        size, _, rate = item.partition("@")
        runs.append((int(size), float(rate) if rate else default_hz))
    return runs


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--realtime", default="10,25,50,100", help="comma-separated N, each with an optional @HZ"
    )
    parser.add_argument("--lockstep", default="", help="comma-separated N")
    parser.add_argument("--rate", type=float, default=20.0)
    parser.add_argument("--window", type=float, default=15.0, help="seconds measured per run")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--no-floor", action="store_true")
    parser.add_argument("--breaks-under", type=float, default=0.5, help="real-time factor")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--figures", type=Path)
    args = parser.parse_args(argv)
    runs = realtime_runs(args.realtime, args.rate)
    locked = [int(x) for x in args.lockstep.split(",") if x]
    results: list[Result] = []
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}", flush=True)
    with tempfile.TemporaryDirectory(prefix="zenfleet-scale-") as tmp:
        work = Path(tmp)
        broken: dict[float, int] = {}
        for n, rate_hz in runs:
            if rate_hz in broken:
                print(f"N = {n} at {rate_hz:g} Hz not run: N = {broken[rate_hz]} broke", flush=True)
                continue
            floor = (
                None
                if args.no_floor
                else raw_floor(n, rate_hz=rate_hz, window_s=args.window, work=work)
            )
            result = fleet(
                n,
                lockstep=False,
                rate_hz=rate_hz,
                window_s=args.window,
                seed=args.seed,
                work=work,
            )
            result.floor = floor
            results.append(result)
            print_table([result])
            if result.rtf < args.breaks_under:
                broken[rate_hz] = n
        for n in locked:
            result = fleet(
                n, lockstep=True, rate_hz=math.inf, window_s=args.window, seed=args.seed, work=work
            )
            results.append(result)
            print_table([result])
    print_table(results)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps([asdict(r) for r in results], indent=1) + "\n")
    if args.figures:
        draw(results, args.figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
