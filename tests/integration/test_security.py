"""Mutual TLS and access control on a real router (deploy/make-configs.py, deploy/tls/).

One router with the generated config, the world and three agents (`zenfleet spawn`), each with
its own certificate. Zenoh denials are silent, so every test checks that nothing arrived or
nothing moved, over a window of world ticks, and then that the allowed path does work (so the
check could fail).
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from fleet_harness import (
    Probe,
    free_port,
    secure_configs,
    wait_port,
    wait_until,
)
from zenfleet.children import ChildGroup
from zenfleet_protocol import keys
from zenfleet_protocol.bus import BusError, BusOptions, make_config, open_session
from zenfleet_protocol.messages import AgentState, SensorPacket, WheelCommand, WorldState

pytestmark = pytest.mark.integration

AGENTS = ("a1", "a2", "a3")
FAKE_TICK = 123_456_789
SCENARIO = """
name = "secure"
seed = 0
[world]
size = [10.0, 6.0]
dt = 0.05
duration = 600.0
[[agents]]
id = "a1"
start = [2.0, 1.5, 0.0]
[[agents]]
id = "a2"
start = [2.0, 3.0, 0.0]
[[agents]]
id = "a3"
start = [2.0, 4.5, 0.0]
"""


@dataclass
class SecureFleet:
    configs: Path
    tls: Path
    port: int
    probe: Probe

    def config(self, name: str) -> Path:
        return self.configs / f"{name}.json5"

    def operator(self, identity: str, *args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "zenfleet", "operator", "--zenoh-config",
             str(self.config(identity)), "--ack-timeout", "1", *args],
            capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL, check=False,
        )  # fmt: skip

    def world_states(self, count: int) -> list[WorldState]:
        """The next ``count`` world states (waits on them)."""
        inbox = self.probe.inboxes[keys.WORLD_STATE]
        inbox.drain()
        got: list[WorldState] = []

        def fold(samples: list[zenoh.Sample]) -> bool:
            got.extend(WorldState.decode(s.payload.to_bytes()) for s in samples)
            return len(got) >= count

        wait_until(inbox, fold, timeout_s=60, what=f"{count} world states")
        return got


@pytest.fixture(scope="module")
def secure(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SecureFleet]:
    tmp = tmp_path_factory.mktemp("secure")
    port = free_port()
    configs = secure_configs(
        tmp,
        routers={"router-a": ["127.0.0.1", "localhost"]},
        agents=list(AGENTS),
        observers=["monitor"],
        listen=[f"tls/127.0.0.1:{port}", f"quic/127.0.0.1:{port}"],
        connect=f"tls/127.0.0.1:{port}",
        extra_certs=["outsider"],
    )
    (tmp / "secure.toml").write_text(SCENARIO)
    group = ChildGroup(log_dir=tmp / "logs")
    try:
        router = group.start(
            "router", ["router", "--zenoh-config", str(configs / "router-a.json5")]
        )
        wait_port(port, router)
        group.start("world", ["world", "--scenario", str(tmp / "secure.toml"),
                              "--zenoh-config", str(configs / "world.json5")])  # fmt: skip
        per_agent = str(configs / "{id}.json5")
        group.start("spawn", ["spawn", "--count", "3", "--zenoh-config", per_agent,
                              "--out", str(tmp / "agents")])  # fmt: skip
        with open_session(BusOptions(zenoh_config=configs / "monitor.json5")) as session:
            probe = Probe(session)
            states = probe.watch(keys.ALL_AGENT_STATES)
            probe.watch(keys.WORLD_STATE)
            for agent in AGENTS:
                probe.watch(keys.agent_sensors(agent))
                probe.watch(keys.agent_wheels(agent))
            idle: set[str] = set()

            def all_idle(samples: list[zenoh.Sample]) -> bool:
                for sample in samples:
                    state = AgentState.decode(sample.payload.to_bytes())
                    if state.status == "idle":
                        idle.add(state.id)
                return idle >= set(AGENTS)

            wait_until(states, all_idle, timeout_s=60, what="three idle agents behind TLS + ACL")
            try:
                yield SecureFleet(configs, tmp / "tls", port, probe)
            finally:
                probe.close()
    finally:
        group.stop_all()


def _poses(states: list[WorldState], agent: str) -> set[tuple[float, float, float]]:
    return {state.agents[agent] for state in states}


def test_goto_without_the_operator_identity_is_refused_and_nothing_moves(
    secure: SecureFleet,
) -> None:
    # An agent's identity and a certificate from the fleet CA that has no role both try.
    for identity, config in (
        ("a2", secure.config("a2")),
        ("outsider", _client_config(secure, "outsider")),
    ):
        result = subprocess.run(
            [sys.executable, "-m", "zenfleet", "operator", "--zenoh-config", str(config),
             "--ack-timeout", "1", "goto", "a1", "8", "1.5"],
            capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL, check=False,
        )  # fmt: skip
        assert result.returncode != 0, f"{identity}: {result.stdout}"
        assert "a1: ok" not in result.stdout
    # The raw query: zero replies, not even an error.
    with open_session(BusOptions(zenoh_config=secure.config("a3"))) as rogue:
        payload = json.dumps({"x": 8.0, "y": 1.5})
        replies = list(rogue.get(keys.agent_ctl("a1", "goto"), payload=payload, timeout=1.0))
        assert replies == []
        replies = list(rogue.get(keys.agent_ctl("*", "goto"), payload=payload, timeout=1.0))
        assert replies == []
    window = secure.world_states(40)  # two seconds of ticks after every attempt
    for agent in AGENTS:
        assert len(_poses(window, agent)) == 1, f"{agent} moved"

    # The operator identity is obeyed: a1 drives off (so the check above could fail).
    result = secure.operator("operator", "goto", "a1", "8", "1.5")
    assert result.returncode == 0 and "a1: ok" in result.stdout, result.stdout + result.stderr
    moved = secure.world_states(40)
    assert moved[-1].agents["a1"][0] > moved[0].agents["a1"][0] + 0.05
    assert len(_poses(moved, "a2")) == 1


def test_only_the_world_may_publish_sensors_and_an_agent_only_its_own_keys(
    secure: SecureFleet,
) -> None:
    fake = SensorPacket(
        tick=FAKE_TICK, t=1.0, pose=(9.0, 5.0, 0.0), wheels=(0.0, 0.0),
        ranges=(2.0,) * 16, contact=False, fields={},
    ).encode()  # fmt: skip
    fake_wheels = WheelCommand(tick=0, wheels=(0.5, 0.5)).encode()
    sensors = secure.probe.inboxes[keys.agent_sensors("a3")]
    wheels = secure.probe.inboxes[keys.agent_wheels("a3")]
    sensors.drain()
    wheels.drain()
    for identity in ("a2", "monitor", "operator"):
        with open_session(BusOptions(zenoh_config=secure.config(identity))) as rogue:
            for _ in range(20):
                rogue.put(keys.agent_sensors("a3"), fake)
                rogue.put(keys.agent_wheels("a3"), fake_wheels)
    window = secure.world_states(40)
    assert len(_poses(window, "a3")) == 1, "a3 moved on injected wheels"
    seen = [SensorPacket.decode(s.payload.to_bytes()) for s in sensors.drain()]
    assert seen, "the world's own sensor packets must still arrive"
    assert all(packet.tick != FAKE_TICK for packet in seen)
    for sample in wheels.drain():
        assert WheelCommand.decode(sample.payload.to_bytes()).wheels == (0.0, 0.0)

    # The same put from the world's identity is delivered (so the check above could fail).
    with open_session(BusOptions(zenoh_config=secure.config("world"))) as world_identity:
        probe_inbox = secure.probe.inboxes[keys.agent_sensors("a3")]

        def fake_arrived(samples: list[zenoh.Sample]) -> bool:
            world_identity.put(keys.agent_sensors("a3"), fake)
            return any(SensorPacket.decode(s.payload.to_bytes()).tick == FAKE_TICK for s in samples)

        wait_until(probe_inbox, fake_arrived, timeout_s=30, what="a put with the world identity")


def _client_config(secure: SecureFleet, name: str, *, mtls: bool = True) -> Path:
    """A client config for a certificate made by the fleet CA but listed in no policy."""
    tls = secure.tls
    config = {
        "mode": "client",
        "connect": {"endpoints": [f"tls/127.0.0.1:{secure.port}"]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {
            "link": {
                "tls": {
                    "root_ca_certificate": str(tls / "ca.pem"),
                    "enable_mtls": mtls,
                    "connect_private_key": str(tls / f"{name}-key.pem"),
                    "connect_certificate": str(tls / f"{name}.pem"),
                }
            }
        },
    }
    path = secure.configs.parent / f"{name}-{'mtls' if mtls else 'nocert'}.json5"
    path.write_text(json.dumps(config))
    return path


def test_plain_tcp_and_certificate_less_sessions_are_refused(secure: SecureFleet) -> None:
    endpoint = f"127.0.0.1:{secure.port}"
    refused = [
        BusOptions(connect=(f"tcp/{endpoint}",)),  # plain TCP to the TLS port
        BusOptions(zenoh_config=_client_config(secure, "outsider", mtls=False)),  # no client cert
    ]
    for options in refused:
        with pytest.raises(BusError, match="cannot reach"), open_session(options):
            pass
    # The same CLI call over plain TCP fails with a one-line error.
    result = subprocess.run(
        [sys.executable, "-m", "zenfleet", "operator", "--connect", f"tcp/{endpoint}", "fleet"],
        capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL, check=False,
    )  # fmt: skip
    assert result.returncode == 1
    assert "cannot reach" in result.stderr
    # With its certificate the outsider connects (so the refusals above are about credentials).
    with open_session(BusOptions(zenoh_config=_client_config(secure, "outsider"))):
        pass


def test_generated_router_config_denies_by_default_and_forbids_plain_tcp(
    secure: SecureFleet,
) -> None:
    config = make_config(BusOptions(zenoh_config=secure.config("router-a")), mode="router")
    acl = json.loads(config.get_json("access_control"))
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert json.loads(config.get_json("transport/link/protocols")) == ["tls", "quic"]
    assert json.loads(config.get_json("transport/link/tx/lease")) == 3000
    for name in ("world", "operator", "monitor", *AGENTS):
        client = make_config(BusOptions(zenoh_config=secure.config(name)))
        assert json.loads(client.get_json("mode")) == "client"
        assert json.loads(client.get_json("transport/link/tls/enable_mtls")) is True


def test_the_committed_secure_example_is_what_the_generator_makes(tmp_path: Path) -> None:
    example = Path(__file__).resolve().parents[2] / "deploy" / "secure-example"
    subprocess.run(
        [sys.executable, str(example.parent / "make-configs.py"), str(tmp_path),
         "--tls-dir", "/etc/zenfleet/tls", "--routers", "router-a,router-b,router-c",
         "--agents", "b1,b2,c1,c2"],
        check=True, capture_output=True, timeout=60,
    )  # fmt: skip
    made = sorted(p.name for p in tmp_path.glob("*.json5"))
    assert made == sorted(p.name for p in example.glob("*.json5"))
    for name in made:
        assert (tmp_path / name).read_text() == (example / name).read_text(), name
        make_config(BusOptions(zenoh_config=example / name))  # zenoh accepts it


def test_an_agent_cannot_impersonate_another_or_answer_its_commands(secure: SecureFleet) -> None:
    with open_session(BusOptions(zenoh_config=secure.config("a2"))) as rogue:
        token = rogue.liveliness().declare_token(keys.alive_agent("ghost"))
        hijack = rogue.declare_queryable(
            keys.agent_ctl_queryable("a1"),
            lambda query: query.reply(query.key_expr, b'{"ok": true, "id": "a1", "hijacked": 1}'),
        )
        try:
            with open_session(BusOptions(zenoh_config=secure.config("operator"))) as operator:
                # Every queryable, no consolidation: a hijacker would add a second reply.
                replies = [
                    r.ok.payload.to_bytes()
                    for r in operator.get(
                        keys.agent_ctl("a1", "stop"),
                        payload="{}",
                        target=zenoh.QueryTarget.ALL,
                        consolidation=zenoh.ConsolidationMode.NONE,
                        timeout=2.0,
                    )
                    if r.ok is not None
                ]
                tokens: set[str] = set()
                for _ in range(10):  # a liveliness query is sometimes answered empty: ask again
                    tokens = {
                        str(r.ok.key_expr).rsplit("/", 1)[-1]
                        for r in operator.liveliness().get(keys.ALL_ALIVE_AGENTS, timeout=2.0)
                        if r.ok is not None
                    }
                    if tokens >= set(AGENTS):
                        break
            assert len(replies) == 1 and b"hijacked" not in replies[0], replies
            assert tokens == set(AGENTS), tokens
        finally:
            hijack.undeclare()
            token.undeclare()
