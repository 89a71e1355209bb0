from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import pytest

from message_fixtures import near_state
from zenfleet_agent.controllers.contract import Controller, ControlOutput, Observation, stopped
from zenfleet_agent.controllers.registry import make_controller
from zenfleet_agent.runtime import AgentRuntime, Outputs, SlotError
from zenfleet_protocol.messages import (
    LOCKSTEP_RESEND_S,
    BodyInfo,
    Enables,
    NearState,
    SensorLayout,
    SensorPacket,
    SlotInfo,
    WorldInfo,
)

ANGLES = tuple(2 * math.pi * i / 8 for i in range(8))


def _info(goal: tuple[float, float] | None = (5.0, 1.0)) -> WorldInfo:
    slot = SlotInfo(
        start=(1.0, 1.0, 0.0),
        goal=goal,
        enable=Enables(),
        body=BodyInfo(radius=0.2, wheel_base=0.3, max_wheel_speed=0.5),
        sensors=SensorLayout(angles=ANGLES, range=2.0, fov=0.3),
    )
    return WorldInfo(
        name="unit",
        size=(6.0, 2.0),
        dt=0.05,
        mode="realtime",
        obstacles=(),
        movers=(),
        fields=(),
        defaults={},
        agents={"a1": slot},
    )


def _packet(tick: int, x: float = 1.0, ranges: tuple[float, ...] = (2.0,) * 8) -> SensorPacket:
    return SensorPacket(
        tick=tick,
        t=tick * 0.05,
        pose=(x, 1.0, 0.0),
        wheels=(0.0, 0.0),
        ranges=ranges,
        contact=False,
        fields={},
    )


def _runtime() -> AgentRuntime:
    return AgentRuntime(
        agent_id="a1",
        controller_name="gotogoal",
        make_controller=lambda p: make_controller("gotogoal", p),
    )


def test_starts_without_a_world_and_stops() -> None:
    runtime = _runtime()
    out = runtime.on_idle(0.0)
    assert out.state.status == "no-world"
    assert out.state.wheels_ref == (0.0, 0.0)


def test_takes_its_slot_and_answers_each_packet_with_wheels_for_that_tick() -> None:
    runtime = _runtime()
    runtime.on_world_info(_info())
    out = runtime.on_sensors(_packet(7), now_s=1.0)
    assert out.wheels is not None and out.wheels.tick == 7
    assert out.wheels.wheels[0] > 0
    assert out.state.status == "driving" and out.state.goal == (5.0, 1.0)
    assert [e.kind for e in out.events] == ["world", "status"]
    assert [e.seq for e in out.events] == [0, 1]


def test_silent_sensors_stop_the_wheels_then_packets_resume_driving() -> None:
    runtime = _runtime()
    runtime.on_world_info(_info())
    runtime.on_sensors(_packet(1), now_s=1.0)
    assert runtime.on_idle(1.2).wheels is None  # within the timeout: heartbeat only
    out = runtime.on_idle(1.6)
    assert out.state.status == "no-world"
    assert out.wheels is not None and out.wheels.wheels == (0.0, 0.0)
    assert out.state.wheels_ref == (0.0, 0.0)
    assert runtime.on_sensors(_packet(2), now_s=2.0).state.status == "driving"


def test_a_slow_world_is_not_lost_before_three_of_its_tick_periods() -> None:
    # dt = 0.8 s ticking at 1.25 Hz: the 0.5 s default would stop the wheels between packets.
    runtime = _runtime()
    runtime.on_world_info(dataclasses.replace(_info(), dt=0.8, period_s=0.8))
    assert runtime.sensor_timeout_s == pytest.approx(2.4)
    runtime.on_sensors(_packet(1), now_s=1.0)
    assert runtime.on_idle(1.0 + 0.9).wheels is None  # a packet is merely due: heartbeat
    assert runtime.on_idle(1.0 + 2.3).wheels is None
    out = runtime.on_idle(1.0 + 2.5)
    assert out.state.status == "no-world" and out.wheels is not None
    runtime.on_world_info(_info())  # a world that does not say: the setting alone
    assert runtime.sensor_timeout_s == 0.5


def test_arrival_is_an_event() -> None:
    runtime = _runtime()
    runtime.on_world_info(_info())
    runtime.on_sensors(_packet(1), now_s=0.0)
    out = runtime.on_sensors(_packet(2, x=4.95), now_s=0.05)
    assert out.state.status == "arrived"
    assert [e.kind for e in out.events] == ["status", "goal_reached"]


def test_no_slot_and_wrong_sensor_count_are_slot_errors() -> None:
    runtime = AgentRuntime(
        agent_id="zz",
        controller_name="gotogoal",
        make_controller=lambda p: make_controller("gotogoal", p),
    )
    with pytest.raises(SlotError, match=r"no slot for agent 'zz'.*a1"):
        runtime.on_world_info(_info())
    runtime = _runtime()
    runtime.on_world_info(_info())
    with pytest.raises(SlotError, match="3 ranges"):
        runtime.on_sensors(_packet(1, ranges=(1.0, 1.0, 1.0)), now_s=0.0)


def test_world_lost_stops_and_forgets_the_world() -> None:
    runtime = _runtime()
    runtime.on_world_info(_info())
    runtime.on_sensors(_packet(1), now_s=0.0)
    out = runtime.on_world_lost()
    assert out.state.status == "no-world" and out.wheels is not None
    assert out.wheels.wheels == (0.0, 0.0)
    assert not runtime.has_world


class _Spy:
    """A controller that records what it observed."""

    name = "spy"

    def __init__(self) -> None:
        self.seen: list[Observation] = []

    def initial_state(self) -> None:
        return None

    def step(self, state: None, obs: Observation) -> tuple[None, ControlOutput]:
        self.seen.append(obs)
        return None, stopped("idle")


def _neighbour_state(
    agent_id: str, tick: int, x: float, *, oa: bool = False, radius_m: float = 0.2
) -> NearState:
    return near_state(agent_id, tick, (x, 0.5, 0.0), oa=oa, radius_m=radius_m)


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_broadcast_states_of_the_others_reach_the_controller_as_neighbours(mode: str) -> None:
    spy = _Spy()
    runtime = AgentRuntime(
        agent_id="a1", controller_name="spy", make_controller=lambda p: spy, listens=True
    )
    info = _info()
    runtime.on_world_info(
        dataclasses.replace(info, mode=mode, agents={**info.agents, "m1": info.agents["a1"]})
    )
    for tick, x in [(3, 2.0), (4, 2.02)]:
        runtime.on_neighbour_state(_neighbour_state("m1", tick, x, radius_m=0.35))
        runtime.on_neighbour_state(_neighbour_state("a1", tick, 9.0))  # its own: ignored
    runtime.on_neighbour_state(_neighbour_state("j9", 4, 4.0, oa=True))  # a joiner: no slot
    runtime.on_neighbour_state(_neighbour_state("far", 4, 7.0))  # beyond the default radius (4.5 m)
    out = runtime.on_sensors(_packet(5), now_s=0.0)
    neighbours = {n.id: n for n in spy.seen[-1].neighbours}
    assert set(neighbours) == {"m1", "j9"}
    m1, j9 = neighbours["m1"], neighbours["j9"]
    assert (m1.radius_m, m1.yields) == (0.35, False)  # the radius its state carries
    assert m1.vx_mps == pytest.approx(0.4) and m1.x_m == pytest.approx(2.02 + 0.4 * 0.05)
    assert (j9.radius_m, j9.yields, j9.vx_mps) == (0.2, True, 0.0)
    # What it heard is in its state: four states of others since the last step, two of them
    # neighbours.
    assert out.state.comm is not None
    assert (out.state.comm.heard, out.state.comm.near) == (4, 2)
    assert out.near is not None and (out.near.id, out.near.tick, out.near.pose) == (
        "a1",
        5,
        (1.0, 1.0, 0.0),
    )
    runtime.on_sensors(_packet(7), now_s=0.1)
    # Two ticks later nobody broadcast tick 6: lockstep hears nobody, realtime extrapolates.
    later = spy.seen[-1].neighbours
    assert later == () if mode == "lockstep" else len(later) == 2


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_lockstep_names_the_neighbours_whose_last_state_is_late(mode: str) -> None:
    runtime = AgentRuntime(
        agent_id="a1", controller_name="spy", make_controller=lambda p: _Spy(), listens=True
    )
    info = _info()
    far = dataclasses.replace(info.agents["a1"], start=(60.0, 1.0, 0.0))
    slots = {**info.agents, "m1": info.agents["a1"], "m2": info.agents["a1"], "m3": far}
    runtime.on_world_info(dataclasses.replace(info, mode=mode, agents=slots))
    lockstep = mode == "lockstep"
    assert runtime.missing_neighbours(_packet(0)) == frozenset()  # nobody sent a state yet
    # Tick 1: every other slot within reach should have sent tick 0 (m3 is 59 m away).
    assert runtime.missing_neighbours(_packet(1)) == ({"m1", "m2"} if lockstep else frozenset())
    runtime.on_neighbour_state(_neighbour_state("m1", 0, 1.0))
    runtime.on_neighbour_state(_neighbour_state("m2", 0, 2.0))
    assert runtime.missing_neighbours(_packet(1)) == frozenset()
    runtime.on_neighbour_state(_neighbour_state("m1", 1, 1.0))
    assert runtime.missing_neighbours(_packet(2)) == ({"m2"} if lockstep else frozenset())


@pytest.mark.parametrize(
    ("args", "error"),
    [
        (b'{"x": 1e6, "y": 1e6}', "goto: goal (1e+06, 1e+06) is not inside the 6 x 2 m arena"),
        (b'{"x": -5, "y": 1}', "goto: goal (-5, 1) is not inside the 6 x 2 m arena"),
        (b'{"x": 5.9, "y": 1}', "(radius 0.2 m)"),  # the body must fit
        (b'{"x": 3, "y": 1, "tolerance": 1e6}', "goto: tolerance 1e+06 is outside [0.01, 10] m"),
    ],
)
def test_goto_outside_the_arena_or_beyond_the_tolerance_range_is_refused(
    args: bytes, error: str
) -> None:
    runtime = _runtime()
    runtime.on_world_info(_info())
    reply = runtime.on_command("goto", args)
    assert not reply.ok and reply.error is not None and error in reply.error
    assert runtime.on_command("goto", b'{"x": 3, "y": 1, "tolerance": 0.5}').ok


def test_a_new_goal_ends_the_old_arrival_at_once() -> None:
    runtime = _runtime()
    runtime.on_world_info(_info(goal=(1.0, 1.0)))  # the start: arrived at the first packet
    runtime.on_sensors(_packet(0), now_s=0.0)
    assert runtime.status == "arrived"
    assert runtime.on_command("goto", b'{"x": 3, "y": 1}').ok
    # The state published with the new goal does not say `arrived` (goto --wait read it so).
    assert runtime.status == "driving"
    assert runtime.on_command("goto", b'{"x": 3, "y": 1}').ok  # the same goal: no change
    assert runtime.status == "driving"


@dataclasses.dataclass
class _Counting:
    """A real controller that records the tick of each of its steps in ``steps``."""

    inner: Controller[Any]
    steps: list[int]
    name: str = "counting"

    def initial_state(self) -> Any:
        return self.inner.initial_state()

    def step(self, state: Any, obs: Observation) -> tuple[Any, ControlOutput]:
        self.steps.append(obs.tick)
        return self.inner.step(state, obs)


def _counting_runtime(
    *, mode: str = "realtime", goal: tuple[float, float] | None = (5.0, 1.0)
) -> tuple[AgentRuntime, list[int]]:
    """A runtime whose controllers (one per world info) all record their steps in one list."""
    steps: list[int] = []
    runtime = AgentRuntime(
        agent_id="a1",
        controller_name="paper",
        make_controller=lambda p: _Counting(make_controller("paper", p), steps),
    )
    runtime.on_world_info(dataclasses.replace(_info(goal=goal), mode=mode))
    return runtime, steps


NEAR_WALL = (0.6,) + (2.0,) * 7


def test_a_repeated_packet_is_answered_again_without_a_step() -> None:
    # A paused world (or a lockstep world waiting on a slow agent) sends its tick again: the
    # controller, the layers and the log see the tick once, and the answer is the same.
    runtime, steps = _counting_runtime()
    first = runtime.on_sensors(_packet(3, ranges=NEAR_WALL), now_s=1.0)
    assert first.wheels is not None and any(r.kind == "sensors" for r in first.records)
    for k in range(5):
        again = runtime.on_sensors(_packet(3, ranges=NEAR_WALL), now_s=1.1 + k)
        assert again.wheels == first.wheels and again.state == first.state
        assert not again.records and not again.events
    assert steps == [3]
    assert runtime.on_idle(5.3).wheels is None  # the repeats kept the world alive
    runtime.on_sensors(_packet(4, ranges=NEAR_WALL), now_s=5.4)
    runtime.on_sensors(_packet(4, x=1.01, ranges=NEAR_WALL), now_s=5.5)  # not the same packet
    assert steps == [3, 4, 4]


#: What an agent may hear between two packets (the ids name them).
_HEARD: list[Callable[[AgentRuntime], object]] = [
    lambda r: r.on_command("goto", b'{"x": 3, "y": 1}'),
    lambda r: r.on_command("stop", b""),
    lambda r: r.on_command("goto", b'{"x": 99, "y": 1}'),  # refused, but heard
    lambda r: r.on_message("hello", {"n": 1}),
]
_HEARD_IDS = ["goto", "stop", "refused", "message"]


@pytest.mark.parametrize(
    "heard",
    [*_HEARD, lambda r: r.on_world_info(dataclasses.replace(_info(), name="another"))],
    ids=[*_HEARD_IDS, "world-info"],
)
def test_a_repeated_packet_is_stepped_again_after_a_command_a_message_or_new_info(
    heard: Callable[[AgentRuntime], object],
) -> None:
    runtime, steps = _counting_runtime()
    runtime.on_sensors(_packet(3), now_s=1.0)
    heard(runtime)
    runtime.on_sensors(_packet(3), now_s=1.1)
    assert steps == [3, 3]


@pytest.mark.parametrize("heard", _HEARD, ids=_HEARD_IDS)
def test_in_lockstep_what_is_heard_during_a_pause_acts_from_the_next_tick(
    heard: Callable[[AgentRuntime], object],
) -> None:
    # The lockstep world steps the tick with the first answer it got and refuses any other:
    # a second step would only put the controller a tick ahead of the world.
    runtime, steps = _counting_runtime(mode="lockstep")
    reference, _ = _counting_runtime(mode="lockstep")
    first = runtime.on_sensors(_packet(3), now_s=1.0)
    reference.on_sensors(_packet(3), now_s=1.0)
    heard(runtime)
    heard(reference)
    again = runtime.on_sensors(_packet(3), now_s=1.1)
    assert steps == [3] and again.wheels == first.wheels
    assert not [r for r in again.records if r.kind == "sensors"]
    after = runtime.on_sensors(_packet(4, x=1.01), now_s=1.2)
    want = reference.on_sensors(_packet(4, x=1.01), now_s=1.2)  # heard once, between ticks
    assert steps == [3, 4] and (after.wheels, after.state) == (want.wheels, want.state)


def test_an_arrival_answered_again_after_a_silence_is_not_announced_again() -> None:
    runtime, steps = _counting_runtime(mode="lockstep", goal=(1.0, 1.0))  # at the goal
    arrived = runtime.on_sensors(_packet(0), now_s=0.0)
    assert arrived.state.status == "arrived"
    assert [e.kind for e in arrived.events].count("goal_reached") == 1
    assert runtime.on_idle(1.0).state.status == "no-world"
    again = runtime.on_sensors(_packet(0), now_s=1.1)
    assert again.state.status == "arrived" and steps == [0]
    assert "goal_reached" not in [e.kind for e in again.events]
    # A new goal while it was silent: the arrival answered again was at the old one.
    runtime.on_idle(2.0)
    assert runtime.on_command("goto", b'{"x": 3, "y": 1}').ok
    moved = runtime.on_sensors(_packet(0), now_s=2.1)
    assert moved.state.status == "driving" and moved.state.goal == (3.0, 1.0) and steps == [0]


def test_a_stop_during_a_pause_stops_the_wheels_at_the_repeated_packet() -> None:
    runtime, _ = _counting_runtime()
    driving = runtime.on_sensors(_packet(3), now_s=1.0)
    assert driving.wheels is not None and driving.wheels.wheels[0] > 0
    assert runtime.on_command("stop", b"").ok
    stopped_out = runtime.on_sensors(_packet(3), now_s=1.1)
    assert stopped_out.wheels is not None and stopped_out.wheels.wheels == (0.0, 0.0)
    assert stopped_out.state.status == "stopped"


def test_after_a_silence_the_same_packet_is_answered_as_before_without_a_step() -> None:
    # A lockstep world that stalled past the sensor timeout sends its tick again when it
    # resumes; it kept the first answer, so a second step would put the controller a tick
    # ahead of the world.
    runtime, steps = _counting_runtime()
    first = runtime.on_sensors(_packet(3, ranges=NEAR_WALL), now_s=1.0)
    silent = runtime.on_idle(2.0)
    assert silent.state.status == "no-world"
    assert silent.wheels is not None and silent.wheels.wheels == (0.0, 0.0)
    again = runtime.on_sensors(_packet(3, ranges=NEAR_WALL), now_s=2.1)
    assert steps == [3]
    assert again.wheels == first.wheels and again.state == first.state
    moves = [(e.data["from"], e.data["to"]) for e in again.events if e.kind == "status"]
    assert moves == [("no-world", first.state.status)]
    assert not [r for r in again.records if r.kind == "sensors"]


def test_after_a_lost_world_the_same_packet_is_stepped_again() -> None:
    runtime, steps = _counting_runtime()
    runtime.on_sensors(_packet(3), now_s=1.0)
    assert runtime.on_world_lost().state.status == "no-world"  # its token went away
    runtime.on_world_info(_info())
    out = runtime.on_sensors(_packet(3), now_s=2.1)
    assert steps == [3, 3] and out.state.status == "driving"
    assert out.wheels is not None and out.wheels.wheels[0] > 0


def test_after_a_world_reset_the_agent_drives_as_in_a_run_from_the_start() -> None:
    # The ticks going back is a world reset: the controller's filters and memory are of a run
    # that is gone (here 32 ticks with a wall ahead), so the answers are a fresh runtime's,
    # and the log samples fall on the same ticks.
    def sampled(outs: list[Outputs]) -> list[int]:
        return [r.tick for out in outs for r in out.records if r.kind == "sensors"]

    replay = [_packet(k, x=1.0 + 0.01 * k) for k in range(12)]
    reset, _ = _counting_runtime()
    fresh, _ = _counting_runtime()
    for runtime in (reset, fresh):
        assert runtime.on_command("set", b'{"name": "log_every", "value": 5}').ok
    for k in range(32):
        reset.on_sensors(_packet(k, x=2.0, ranges=NEAR_WALL), now_s=k * 0.05)
    after = [reset.on_sensors(p, now_s=p.t) for p in replay]
    want = [fresh.on_sensors(p, now_s=p.t) for p in replay]
    assert [(o.wheels, o.state) for o in after] == [(o.wheels, o.state) for o in want]
    resets = [(r.tick, r.data) for out in after for r in out.records if r.kind == "world_reset"]
    assert resets == [(0, {"from_tick": 31, "to_tick": 0})]
    assert sampled(after) == sampled(want) == [0, 5, 10]


def test_in_lockstep_the_sensors_are_not_lost_before_three_resend_periods() -> None:
    runtime = _runtime()
    assert runtime.on_command("set", b'{"name": "sensor_timeout", "value": 0.05}').ok
    runtime.on_world_info(dataclasses.replace(_info(), mode="lockstep"))
    assert runtime.sensor_timeout_s == pytest.approx(3 * LOCKSTEP_RESEND_S)
    runtime.on_world_info(_info())  # realtime at its own period: the setting
    assert runtime.sensor_timeout_s == pytest.approx(0.05)
