"""How fast does ``operator collect`` bring a Layer-4 log home? Chunk sizes side by side.

    .venv/bin/python benchmarks/operator_collect.py [--records 50000] [--chunks 256,1000,10000]

Pre-fills one agent's durable memory with N realistic sensor records (16 ranges each), then
starts a real router and a real ``zenfleet agent`` serving that memory on ``@log``, and runs
the operator's :func:`zenfleet_operator.collect.collect` in this process into a fresh SQLite
store per chunk size (then once more into the same store: the incremental no-op). Prints a
Markdown table; the ratios come from the same run.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

from zenfleet_agent.memory.store import Memory
from zenfleet_operator.client import FleetClient
from zenfleet_operator.collect import collect
from zenfleet_operator.store import LogStore
from zenfleet_protocol.bus import BusOptions
from zenfleet_protocol.messages import LogRecord


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _fill(log_dir: Path, agent_id: str, count: int) -> None:
    memory = Memory(log_dir, agent_id, retain=count * 2)
    batch = []
    for seq in range(count):
        batch.append(
            LogRecord(
                seq=seq,
                tick=seq,
                t=seq * 0.05,
                kind="sensors",
                data={
                    "pose": [1.0 + seq * 1e-4, 2.0, 0.1],
                    "wheels": [0.5, 0.5],
                    "ranges": [2.0 - (i % 5) * 0.1 for i in range(16)],
                    "contact": False,
                },
            )
        )
        if len(batch) == 5000:
            memory.write(batch)
            batch = []
    memory.write(batch)
    memory.close()


def _wait_port(port: int, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)  # the router has no other readiness signal
    raise SystemExit(f"router did not listen on {port}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", type=int, default=50_000)
    parser.add_argument("--chunks", default="256,1000,10000")
    args = parser.parse_args()
    chunks = [int(c) for c in args.chunks.split(",")]
    port, namespace = _free_port(), f"bench-{uuid.uuid4().hex[:8]}"
    endpoint = f"tcp/127.0.0.1:{port}"
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        _fill(tmp / "logs", "b1", args.records)
        procs = []
        try:
            cmd = [sys.executable, "-m", "zenfleet"]
            procs.append(subprocess.Popen([*cmd, "router", "--listen", endpoint]))
            _wait_port(port)
            bus = ["--connect", endpoint, "--namespace", namespace]
            procs.append(
                subprocess.Popen(
                    [*cmd, "agent", "--id", "b1", "--log-dir", str(tmp / "logs"), *bus]
                )
            )
            options = BusOptions(connect=(endpoint,), namespace=namespace)
            with FleetClient.connect(options=options, name="bench") as client:
                deadline = time.monotonic() + 30
                while "b1" not in client.alive_ids() and time.monotonic() < deadline:
                    client.wait(0.2)
                rows = []
                for chunk in chunks:
                    store_path = tmp / f"store-{chunk}.sqlite"
                    with LogStore(store_path) as store:
                        start = time.perf_counter()
                        (summary,) = collect(client, store, ["b1"], chunk=chunk, timeout_s=30)
                        first_s = time.perf_counter() - start
                        start = time.perf_counter()
                        (again,) = collect(client, store, ["b1"], chunk=chunk, timeout_s=30)
                        again_s = time.perf_counter() - start
                    assert summary.ok and summary.gaps == 0, summary.line()
                    rows.append((chunk, summary.fetched, first_s, again.fetched, again_s))
        finally:
            for proc in reversed(procs):
                proc.send_signal(signal.SIGTERM)
            for proc in reversed(procs):
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
    base = rows[0][1] / rows[0][2]
    print(f"{args.records} records, {os.cpu_count()} cores, {time.strftime('%Y-%m-%d')}")
    print("| chunk | records | time | records/s | ratio | second collect |")
    print("|---|---|---|---|---|---|")
    for chunk, fetched, first_s, again_n, again_s in rows:
        rate = fetched / first_s
        print(
            f"| {chunk} | {fetched} | {first_s:.2f} s | {rate:,.0f} | {rate / base:.2f}× "
            f"| {again_n} new in {again_s * 1000:.0f} ms |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
