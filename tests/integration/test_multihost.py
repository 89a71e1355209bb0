"""A fleet across four "hosts" (network namespaces on one bridge), with a dropped link.

Host A runs a router and the world, hosts B and C a router each and two agents (`zenfleet
spawn`), host D a router, the operator (one-shot `zenfleet operator goto`) and a probe that
prints what it hears. Every link between hosts is mutual TLS through the routers, with the
access control of deploy/make-configs.py. B's link is then taken down for a few seconds: B's
agents must stop (wheels 0, status no-world), the world must hold their bodies, and on link up
they resume and arrive. The times measured are printed (run with -s to see them).

Needs root (ip netns); without it the test is skipped and says why, except in CI (CI=true or
ZENFLEET_REQUIRE_NETNS=1), where it fails instead.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from fleet_harness import secure_configs
from zenfleet.children import Child, ChildGroup

pytestmark = pytest.mark.integration

SUBNET = "10.77.0"
HOSTS = {"a": 1, "b": 2, "c": 3, "d": 4}
PORT = 7447
LEASE_S = 3.0  # deploy/make-configs.py default
STARTUP_TIMEOUT_S = 90.0
MOVE_TIMEOUT_S = 90.0

SCENARIO = """
name = "multihost"
seed = 0
[world]
size = [10.0, 6.0]
dt = 0.05
duration = 600.0
[[agents]]
id = "b1"
start = [1.0, 1.0, 0.0]
goal = [8.5, 1.0]
[[agents]]
id = "b2"
start = [1.0, 2.2, 0.0]
goal = [8.5, 2.2]
[[agents]]
id = "c1"
start = [1.0, 3.4, 0.0]
goal = [8.5, 3.4]
[[agents]]
id = "c2"
start = [1.0, 4.6, 0.0]
goal = [8.5, 4.6]
"""

# The probe of a host: prints one JSON line per agent state, liveliness change, and every 4th
# world state. Timestamps are CLOCK_MONOTONIC, which all namespaces share with the test.
PROBE = r"""
import json, sys, time
from pathlib import Path
import zenoh
from zenfleet_protocol import keys
from zenfleet_protocol.bus import BusOptions, open_session
from zenfleet_protocol.channels import Inbox
from zenfleet_protocol.messages import AgentState, WorldState
from zenfleet_protocol.process import StopFlag, stop_on_signals

inbox = Inbox(100000)
def out(**fields):
    print(json.dumps({"t": time.monotonic(), **fields}), flush=True)
def keep(kind):
    return lambda x: inbox.put((kind, x.payload.to_bytes()))
options = BusOptions(zenoh_config=Path(sys.argv[1]))
with stop_on_signals(StopFlag()) as stop, open_session(options) as s:
    subs = [
        s.declare_subscriber(keys.ALL_AGENT_STATES, keep("state")),
        s.declare_subscriber(keys.WORLD_STATE, keep("world")),
        s.liveliness().declare_subscriber(
            "zenfleet/alive/**",
            lambda x: inbox.put(("alive", (str(x.key_expr), x.kind == zenoh.SampleKind.PUT))),
            history=True,
        ),
    ]
    out(k="ready")
    while not stop.is_set():
        inbox.wait(0.2)
        for kind, data in inbox.drain():
            if kind == "alive":
                out(k="alive", key=data[0], up=data[1])
            elif kind == "state":
                st = AgentState.decode(data)
                out(k="state", id=st.id, status=st.status, pose=list(st.pose),
                    goal=list(st.goal) if st.goal else None, wheels=list(st.wheels_ref))
            else:
                ws = WorldState.decode(data)
                if ws.tick % 4 == 0:
                    out(k="world", tick=ws.tick, agents={k: list(v) for k, v in ws.agents.items()})
    for sub in subs:
        sub.undeclare()
"""


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=20)


def _netns_unavailable() -> str | None:
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add); this run is not root"
    probe = f"zfprobe{uuid.uuid4().hex[:8]}"
    try:
        _ip("netns", "add", probe)
    except (OSError, subprocess.SubprocessError) as exc:
        detail = getattr(exc, "stderr", "") or str(exc)
        return f"cannot create a network namespace here (ip netns add failed: {detail.strip()})"
    try:
        _ip("-n", probe, "link", "add", "br0", "type", "bridge")
    except subprocess.CalledProcessError as exc:
        return f"cannot create a bridge in a network namespace: {exc.stderr.strip()}"
    finally:
        subprocess.run(["ip", "netns", "del", probe], check=False, capture_output=True, timeout=20)
    return None


@dataclass
class Net:
    """Four host namespaces on a bridge that lives in a fifth ("switch") namespace."""

    run: str
    made: list[str] = field(default_factory=list)

    def ns(self, host: str) -> str:
        return f"{self.run}-{host}"

    @property
    def switch(self) -> str:
        return f"{self.run}-sw"

    def addr(self, host: str) -> str:
        return f"{SUBNET}.{HOSTS[host]}"

    def exec_prefix(self, host: str) -> list[str]:
        return ["ip", "netns", "exec", self.ns(host)]

    def create(self) -> None:
        for name in (self.switch, *(self.ns(h) for h in HOSTS)):
            _ip("netns", "add", name)
            self.made.append(name)
            _ip("-n", name, "link", "set", "lo", "up")
        _ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
        _ip("-n", self.switch, "link", "set", "br0", "up")
        for host in HOSTS:
            port = f"p{host}"
            _ip(
                "link", "add", "eth0", "netns", self.ns(host), "type", "veth",
                "peer", "name", port, "netns", self.switch,
            )  # fmt: skip
            _ip("-n", self.switch, "link", "set", port, "master", "br0", "up")
            _ip("-n", self.ns(host), "addr", "add", f"{self.addr(host)}/24", "dev", "eth0")
            _ip("-n", self.ns(host), "link", "set", "eth0", "up")

    def link(self, host: str, *, up: bool) -> None:
        """Unplug or plug the host's cable (its port on the bridge)."""
        _ip("-n", self.switch, "link", "set", f"p{host}", "up" if up else "down")

    def destroy(self) -> None:
        for name in reversed(self.made):
            subprocess.run(
                ["ip", "netns", "del", name], check=False, capture_output=True, timeout=20
            )
        self.made.clear()


class ProbeLog:
    """The JSON lines of one probe process, collected by a reader thread."""

    def __init__(self, process: subprocess.Popen[str], name: str) -> None:
        self.process = process
        self.name = name
        self.lines: list[dict[str, Any]] = []
        self._cond = threading.Condition()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for raw in self.process.stdout:
            try:
                line = json.loads(raw)
            except ValueError:
                continue
            with self._cond:
                self.lines.append(line)
                self._cond.notify_all()

    def wait_for(
        self, predicate: Callable[[list[dict[str, Any]]], bool], *, timeout_s: float, what: str
    ) -> float:
        """Wait until ``predicate(lines)`` holds; return the time (monotonic) it first did."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not predicate(self.lines):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise AssertionError(f"{self.name}: timed out after {timeout_s:.0f} s: {what}")
                if self.process.poll() is not None:
                    raise AssertionError(f"{self.name} exited while waiting for {what}")
                self._cond.wait(min(remaining, 0.5))
            return float(self.lines[-1]["t"])

    def close(self) -> None:
        """After the process ended: let the reader finish, close the pipe."""
        self._thread.join(timeout=5)
        if self.process.stdout is not None:
            self.process.stdout.close()

    def snapshot(self) -> list[dict[str, Any]]:
        with self._cond:
            return list(self.lines)


def last_states(lines: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    states: dict[str, dict[str, Any]] = {}
    for line in lines:
        if line["k"] == "state":
            states[line["id"]] = line
    return states


def alive_agents(lines: list[dict[str, Any]]) -> set[str]:
    live: set[str] = set()
    for line in lines:
        if line["k"] == "alive" and line["key"].startswith("zenfleet/alive/agent/"):
            agent = line["key"].rsplit("/", 1)[-1]
            (live.add if line["up"] else live.discard)(agent)
    return live


def world_alive(lines: list[dict[str, Any]]) -> bool:
    up = False
    for line in lines:
        if line["k"] == "alive" and line["key"] == "zenfleet/alive/world":
            up = line["up"]
    return up


@dataclass
class Hosts:
    net: Net
    configs: Path
    group: ChildGroup
    probes: list[ProbeLog] = field(default_factory=list)

    def start(self, host: str, name: str, args: list[str]) -> Child:
        return self.group.start(f"{host}-{name}", args, prefix=self.net.exec_prefix(host))

    def config(self, name: str) -> str:
        return str(self.configs / f"{name}.json5")

    def start_router(self, host: str) -> Child:
        args = ["router", "--zenoh-config", self.config(f"router-{host}")]
        if host != "a":
            args += ["--connect", f"quic/{self.net.addr('a')}:{PORT}"]
        return self.start(host, "router", args)

    def start_probe(self, host: str, identity: str) -> ProbeLog:
        with (self.group.log_dir / f"{host}-probe.err").open("w") as err:
            process = subprocess.Popen(
                [*self.net.exec_prefix(host), sys.executable, "-c", PROBE, self.config(identity)],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=err,
                text=True,
                start_new_session=True,
            )
        probe = ProbeLog(process, f"probe on host {host}")
        self.probes.append(probe)
        return probe

    def operator(self, *args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [
                *self.net.exec_prefix("d"), sys.executable, "-m", "zenfleet", "operator",
                "--zenoh-config", self.config("operator"), *args,
            ],
            capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL, check=False,
        )  # fmt: skip

    def close(self) -> None:
        for probe in self.probes:
            if probe.process.poll() is None:
                probe.process.terminate()
            try:
                probe.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                probe.process.kill()
                probe.process.wait()
            probe.close()
        self.group.stop_all()


def wait_log(child: Child, text: str, timeout_s: float) -> None:
    """Wait for ``text`` in the child's log: the router's only readiness signal."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert child.exited() is None, f"{child.name} exited: {child.last_line()}"
        if text in child.log_path.read_text(errors="replace"):
            return
        time.sleep(0.1)  # polling a log file: there is nothing to wait on
    raise AssertionError(f"{child.name} did not log {text!r} within {timeout_s:.0f} s")


@pytest.fixture
def hosts(tmp_path: Path) -> Iterator[Hosts]:
    reason = _netns_unavailable()
    if reason is not None:
        if os.environ.get("ZENFLEET_REQUIRE_NETNS") == "1" or os.environ.get("CI") == "true":
            pytest.fail(f"CI must run the multi-host test, but {reason}")
        pytest.skip(reason)
    net = Net(run=f"zf{uuid.uuid4().hex[:8]}")
    routers = {f"router-{h}": [net.addr(h), "127.0.0.1", "localhost"] for h in HOSTS}
    configs = secure_configs(
        tmp_path,
        routers=routers,
        agents=["b1", "b2", "c1", "c2"],
        observers=["probe-b", "probe-d"],
        listen=[f"tls/0.0.0.0:{PORT}", f"quic/0.0.0.0:{PORT}"],
        connect=f"tls/127.0.0.1:{PORT}",
    )
    (tmp_path / "multihost.toml").write_text(SCENARIO)
    h = Hosts(net=net, configs=configs, group=ChildGroup(log_dir=tmp_path / "logs"))
    h.group.log_dir.mkdir(parents=True, exist_ok=True)
    try:
        net.create()
        yield h
    finally:
        try:
            h.close()
        finally:
            net.destroy()


def _x(line: dict[str, Any], agent: str) -> float:
    return float(line["agents"][agent][0])


def test_fleet_across_hosts_survives_a_dropped_link(hosts: Hosts, tmp_path: Path) -> None:
    t0 = time.monotonic()
    routers = {h: hosts.start_router(h) for h in HOSTS}
    for router in routers.values():
        wait_log(router, "listening on", STARTUP_TIMEOUT_S)
    hosts.start("a", "world", ["world", "--scenario", str(tmp_path / "multihost.toml"),
                               "--zenoh-config", hosts.config("world")])  # fmt: skip
    probe_d = hosts.start_probe("d", "probe-d")
    probe_b = hosts.start_probe("b", "probe-b")
    for host in ("b", "c"):
        hosts.start(host, "spawn", [
            "spawn", "--count", "2", "--prefix", host, "--zenoh-config",
            str(hosts.configs / "{id}.json5"), "--out", str(hosts.group.log_dir / f"{host}-agents"),
        ])  # fmt: skip
    agents = {"b1", "b2", "c1", "c2"}
    t_up = probe_d.wait_for(
        lambda ls: (
            world_alive(ls)
            and {a for a, s in last_states(ls).items() if s["status"] == "driving"} >= agents
        ),
        timeout_s=STARTUP_TIMEOUT_S,
        what="the world and all four agents driving, seen from host D",
    )
    fleet_up_s = t_up - t0

    # The operator on host D commands one agent on each agent host; both acknowledge.
    for agent, goal in (("b1", ("8.0", "1.0")), ("c1", ("8.0", "3.4"))):
        result = hosts.operator("goto", agent, *goal)
        assert result.returncode == 0, result.stdout + result.stderr
        assert f"{agent}: ok" in result.stdout
    probe_d.wait_for(
        lambda ls: all(
            last_states(ls).get(a, {}).get("goal") == [8.0, y]
            for a, y in (("b1", 1.0), ("c1", 3.4))
        ),
        timeout_s=30,
        what="the new goals of b1 and c1 in their states",
    )

    # Unplug host B once its agents are under way.
    probe_d.wait_for(
        lambda ls: any(
            line["k"] == "world" and min(_x(line, "b1"), _x(line, "b2")) > 1.8 for line in ls
        ),
        timeout_s=MOVE_TIMEOUT_S,
        what="b1 and b2 under way",
    )
    hosts.net.link("b", up=False)
    t_down = time.monotonic()
    mark_b = len(probe_b.snapshot())
    mark_d = len(probe_d.snapshot())

    def stopped_on_b(ls: list[dict[str, Any]]) -> bool:
        states = last_states(ls[mark_b:])
        return all(
            states.get(a, {}).get("status") == "no-world" and states[a]["wheels"] == [0.0, 0.0]
            for a in ("b1", "b2")
        )

    t_stopped = probe_b.wait_for(stopped_on_b, timeout_s=30, what="b1, b2 stopped: no-world")
    t_gone = probe_d.wait_for(
        lambda ls: not (alive_agents(ls) & {"b1", "b2"}),
        timeout_s=30,
        what="b1 and b2 gone from the fleet as seen from host D",
    )
    # Stay down a little longer, then check the world held B's bodies while C's drove on.
    probe_d.wait_for(
        lambda ls: ls[-1]["t"] > t_gone + 1.0, timeout_s=30, what="one more second of states"
    )
    hosts.net.link("b", up=True)
    t_link_up = time.monotonic()
    held = [
        line for line in probe_d.snapshot()[mark_d:]
        if line["k"] == "world" and t_down + 1.0 <= line["t"] <= t_link_up
    ]  # fmt: skip
    assert len(held) >= 5, "too few world states during the outage"
    for agent in ("b1", "b2"):
        poses = {tuple(line["agents"][agent]) for line in held}
        assert len(poses) == 1, f"the world moved {agent} while its host was cut off: {poses}"
    assert _x(held[-1], "c2") > _x(held[0], "c2") + 0.2, "host C's agents stopped too"

    mark_d = len(probe_d.snapshot())
    t_back = probe_d.wait_for(
        lambda ls: (
            {a for a, s in last_states(ls[mark_d:]).items() if s["status"] == "driving"}
            >= {"b1", "b2"}
        ),
        timeout_s=60,
        what="b1 and b2 driving again after the link returned",
    )
    # Commands reach host B again after the outage.
    result = hosts.operator("goto", "b2", "7.5", "2.2")
    assert result.returncode == 0 and "b2: ok" in result.stdout, result.stdout + result.stderr
    t_arrived = probe_d.wait_for(
        lambda ls: all(last_states(ls).get(a, {}).get("status") == "arrived" for a in agents),
        timeout_s=MOVE_TIMEOUT_S,
        what="every agent arrived",
    )
    final = last_states(probe_d.snapshot())
    assert abs(final["b1"]["pose"][0] - 8.0) < 0.3 and abs(final["c1"]["pose"][0] - 8.0) < 0.3
    assert abs(final["b2"]["pose"][0] - 7.5) < 0.3 and abs(final["c2"]["pose"][0] - 8.5) < 0.3
    print(
        f"\nmultihost: fleet up across 4 hosts in {fleet_up_s:.1f} s; link B down: "
        f"agents on B stopped after {t_stopped - t_down:.2f} s, "
        f"world/host D saw B's agents gone after {t_gone - t_down:.2f} s (lease {LEASE_S:g} s); "
        f"link up: B's agents driving again after {t_back - t_link_up:.2f} s; "
        f"all arrived {t_arrived - t_link_up:.1f} s after link up"
    )
