"""A lockstep world over real processes compared with the in-process run of its scenario."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import zenoh

from zenfleet.bench.runner import NearExchange, make_runtime
from zenfleet.children import Child
from zenfleet_agent.controllers.registry import DEFAULT_CONTROLLER
from zenfleet_protocol.messages import SensorPacket, WheelCommand, WorldInfo, WorldState
from zenfleet_world.engine import WorldEngine
from zenfleet_world.info import sensor_packet, world_info
from zenfleet_world.scenario import load_scenario


def in_process(
    scenario_name: str, ticks: int, *, commands: Mapping[int, Sequence[Command]] = {}
) -> dict[int, WorldState]:
    """The reference run: engine and agent runtimes through the same codecs, no Zenoh;
    ``commands[k]`` are given to their agents just before the packets of tick k."""
    scenario = load_scenario(scenario_name)
    engine = WorldEngine(scenario)
    info = WorldInfo.decode(world_info(scenario, mode="lockstep").encode())
    runtimes = {i: make_runtime(i, DEFAULT_CONTROLLER, info) for i in engine.agent_ids}
    states: dict[int, WorldState] = {}
    contacts: tuple[tuple[str, str], ...] = ()
    # Layer 6 as over Zenoh, as zenfleet.bench.runner hands it over.
    exchange = NearExchange()
    listeners = {i: r for i, r in runtimes.items() if r.listening is not None}
    for _ in range(ticks + 1):
        for command in commands.get(engine.tick, ()):
            assert runtimes[command.agent_id].on_command(command.verb, command.payload).ok
        states[engine.tick] = WorldState(
            tick=engine.tick,
            t=engine.t_s,
            agents=engine.poses(),
            movers=engine.movers(),
            contacts=contacts,
        )
        readings = engine.sense()
        exchange.deliver(listeners, {i: readings[i].pose[:2] for i in listeners})
        wheels = {}
        for agent_id, reading in readings.items():
            packet = sensor_packet(reading, tick=engine.tick, t_s=engine.t_s)
            out = runtimes[agent_id].on_sensors(SensorPacket.decode(packet.encode()), packet.t)
            assert out.wheels is not None
            wheels[agent_id] = WheelCommand.decode(out.wheels.encode()).wheels
            exchange.publish(runtimes[agent_id], out.near)
        contacts = tuple(engine.step(wheels))
    return states


@dataclass(frozen=True)
class Command:
    agent_id: str
    verb: str
    payload: bytes


@dataclass
class Ticks:
    """The world's states as received: the first state of each tick, and how often each tick
    was sent. ``from_tick_0`` ignores every state before the first one of tick 0 (after a
    reset, states of the run before may still be on their way)."""

    world: Child
    from_tick_0: bool = False
    got: dict[int, WorldState] = field(default_factory=dict)
    sent: Counter[int] = field(default_factory=Counter)

    def fold(self, samples: list[zenoh.Sample]) -> None:
        for sample in samples:
            state = WorldState.decode(sample.payload.to_bytes())
            if self.from_tick_0 and state.tick != 0 and 0 not in self.got:
                continue
            self.got.setdefault(state.tick, state)
            self.sent[state.tick] += 1
        assert self.world.exited() in (None, 0), self.world.last_line()

    def reached(self, tick: int) -> Callable[[list[zenoh.Sample]], bool]:
        def seen(samples: list[zenoh.Sample]) -> bool:
            self.fold(samples)
            return tick in self.got

        return seen

    def assert_in_process(
        self, scenario_name: str, ticks: int, *, commands: Mapping[int, Sequence[Command]] = {}
    ) -> None:
        """Every tick from 0 on, once, and each of the first ``ticks`` + 1 equal to the
        in-process run's (exact floats)."""
        assert sorted(self.got) == list(range(len(self.got)))
        want = in_process(scenario_name, ticks, commands=commands)
        for tick in range(ticks + 1):
            state, reference = self.got[tick], want[tick]
            assert state.agents == reference.agents, f"tick {tick}"
            assert state.movers == reference.movers, f"tick {tick}"
            assert state.contacts == reference.contacts, f"tick {tick}"
