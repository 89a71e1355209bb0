"""Harness for integration tests: real processes over real Zenoh on loopback.

Each test gets a free port and a unique namespace.

Tests wait on liveliness and messages, never on bare sleeps, and every process a test starts
is stopped in teardown, even when the test fails.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

import zenoh

from zenfleet.children import Child, ChildGroup
from zenfleet_protocol import keys
from zenfleet_protocol.bus import BusOptions, open_session
from zenfleet_protocol.channels import Inbox
from zenfleet_protocol.messages import CommandReply

T = TypeVar("T")
REPO = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def wait_port(port: int, child: Child, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert child.exited() is None, f"{child.name} exited: {child.last_line()}"
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)  # polling the router's socket: it has no other readiness signal
    raise AssertionError(f"router did not listen on {port}")


@dataclass
class Probe:
    """The test's own Zenoh client: collects samples of the keys it is asked to watch."""

    session: zenoh.Session
    inboxes: dict[str, Inbox[zenoh.Sample]] = field(default_factory=dict)
    _handles: list[object] = field(default_factory=list)

    def watch(self, key: str) -> Inbox[zenoh.Sample]:
        inbox: Inbox[zenoh.Sample] = Inbox(100_000)
        self._handles.append(self.session.declare_subscriber(key, inbox.put))
        self.inboxes[key] = inbox
        return inbox

    def watch_liveliness(self, key: str) -> Inbox[zenoh.Sample]:
        inbox: Inbox[zenoh.Sample] = Inbox(100_000)
        self._handles.append(
            self.session.liveliness().declare_subscriber(key, inbox.put, history=True)
        )
        return inbox

    def world_ctl(self, verb: str) -> CommandReply:
        """Send ``zenfleet/world/@ctl/<verb>`` and return the world's one reply."""
        replies = list(self.session.get(keys.world_ctl(verb), timeout=10.0))
        assert len(replies) == 1 and replies[0].ok is not None, verb
        return CommandReply.decode(replies[0].ok.payload.to_bytes())

    def close(self) -> None:
        for handle in self._handles:
            handle.undeclare()  # type: ignore[attr-defined]


def wait_until(
    inbox: Inbox[T], fold: Callable[[list[T]], bool], *, timeout_s: float, what: str
) -> None:
    """Drain ``inbox`` into ``fold`` until it returns True, or fail after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        inbox.wait(min(0.2, max(0.0, deadline - time.monotonic())))
        if fold(inbox.drain()):
            return
    raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")


@dataclass
class Fleet:
    """Router + world + agents as real OS processes, plus a probe session."""

    tmp: Path
    port: int
    namespace: str
    group: ChildGroup
    probe: Probe | None = None

    @property
    def endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.port}"

    @property
    def bus(self) -> list[str]:
        return ["--connect", self.endpoint, "--namespace", self.namespace]

    def start_router(self) -> Child:
        router = self.group.start("router", ["router", "--listen", self.endpoint])
        wait_port(self.port, router)
        return router

    def open_probe(self) -> Probe:
        options = BusOptions(connect=(self.endpoint,), namespace=self.namespace)
        self._session_cm = open_session(options)
        self.probe = Probe(self._session_cm.__enter__())
        return self.probe

    def start_world(self, scenario: str = "default", *extra: str) -> Child:
        return self.group.start("world", ["world", "--scenario", scenario, *self.bus, *extra])

    def start_agent(self, agent_id: str, *extra: str) -> Child:
        return self.group.start(f"agent-{agent_id}", ["agent", "--id", agent_id, *self.bus, *extra])

    def close(self) -> None:
        try:
            if self.probe is not None:
                self.probe.close()
                self._session_cm.__exit__(None, None, None)
        finally:
            self.group.stop_all()


def zenfleet(
    *args: str, timeout_s: float = 60.0, cwd: Path | None = None
) -> subprocess.CompletedProcess[str]:
    """Run ``python -m zenfleet ARGS`` to completion and capture its output."""
    return subprocess.run(
        [sys.executable, "-m", "zenfleet", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        cwd=cwd or REPO,
        stdin=subprocess.DEVNULL,
        check=False,
    )


def run_up(out: Path, *extra: str, timeout_s: float = 180.0) -> subprocess.CompletedProcess[str]:
    """``zenfleet up`` on a free port, in a fresh namespace, writing to ``out``, plain output."""
    return zenfleet(
        "up",
        "--listen",
        f"tcp/127.0.0.1:{free_port()}",
        "--namespace",
        f"test-{uuid.uuid4().hex[:12]}",
        "--out",
        str(out),
        "--no-progress",
        *extra,
        timeout_s=timeout_s,
    )


def agent_ids_alive(samples: list[zenoh.Sample], live: set[str]) -> set[str]:
    """Fold liveliness samples into the set of live agent ids."""
    for sample in samples:
        agent_id = keys.parse_alive_agent(str(sample.key_expr))
        if sample.kind == zenoh.SampleKind.PUT:
            live.add(agent_id)
        else:
            live.discard(agent_id)
    return live


DEPLOY = Path(__file__).resolve().parents[1] / "deploy"


def secure_configs(
    out: Path,
    *,
    routers: dict[str, Sequence[str]],
    agents: Sequence[str],
    observers: Sequence[str] = ("monitor",),
    listen: Sequence[str],
    connect: str,
    extra_certs: Sequence[str] = (),
) -> Path:
    """Make a CA, certificates and mTLS + access-control configs with the deploy/ scripts.

    ``routers`` maps each router CN to its SANs. Returns the folder of ``NAME.json5`` files;
    certificates are in ``out/tls`` (also one per ``extra_certs`` name, for outsiders).
    """
    tls = out / "tls"
    specs = [f"{name}={','.join(sans)}" for name, sans in routers.items()]
    names = ["world", "operator", *observers, *agents, *extra_certs]
    subprocess.run(
        ["bash", str(DEPLOY / "tls" / "make-certs.sh"), str(tls), *specs, *names],
        check=True,
        capture_output=True,
        timeout=120,
    )
    configs = out / "configs"
    subprocess.run(
        [
            sys.executable,
            str(DEPLOY / "make-configs.py"),
            str(configs),
            "--tls-dir",
            str(tls),
            "--routers",
            ",".join(routers),
            "--agents",
            ",".join(agents),
            "--observers",
            ",".join(observers),
            *(arg for endpoint in listen for arg in ("--listen", endpoint)),
            "--connect",
            connect,
        ],
        check=True,
        capture_output=True,
        timeout=60,
    )
    return configs
