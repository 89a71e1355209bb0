"""The ``zenfleet/world/info`` message of a scenario, and an agent's sensor packet of a tick
(pure: the world service and the in-process bench build them the same way)."""

from __future__ import annotations

from zenfleet_protocol import limits
from zenfleet_protocol.messages import (
    BodyInfo,
    Enables,
    SensorLayout,
    SensorPacket,
    SlotInfo,
    WorldInfo,
)
from zenfleet_world.engine import BodyReading
from zenfleet_world.scenario import AgentSpec, Scenario, ScenarioError

__all__ = ["sensor_packet", "wire_checked", "world_info"]


def wire_checked(scenario: Scenario) -> Scenario:
    """``scenario`` if its world info fits one message on the wire (ScenarioError otherwise,
    naming the file): thousands of many-pointed polygons or long mover paths can exceed what
    every decoder takes, though each value is within its own limit."""
    size = len(world_info(scenario, mode="realtime").encode())
    if size > limits.MAX_PAYLOAD_BYTES:
        raise ScenarioError(
            f"{scenario.source}: its world info is {size} bytes, more than the "
            f"{limits.MAX_PAYLOAD_BYTES} a message may carry (fewer or simpler obstacles)"
        )
    return scenario


def sensor_packet(reading: BodyReading, *, tick: int, t_s: float, run: int = 0) -> SensorPacket:
    """``zenfleet/agent/<id>/sensors`` of tick ``tick`` (at ``t_s``, of the world's ``run``)
    from a body's reading."""
    return SensorPacket(
        tick=tick,
        t=t_s,
        pose=reading.pose,
        wheels=reading.wheels,
        ranges=reading.ranges,
        contact=reading.contact,
        fields=reading.fields,
        run=run,
    )


def _slot(agent: AgentSpec) -> SlotInfo:
    return SlotInfo(
        start=agent.start,
        goal=agent.goal,
        enable=Enables(drive=agent.enable.drive, dtg=agent.enable.dtg, oa=agent.enable.oa),
        body=BodyInfo(
            radius=agent.body.radius_m,
            wheel_base=agent.body.wheel_base_m,
            max_wheel_speed=agent.body.max_wheel_speed_mps,
        ),
        sensors=SensorLayout(
            angles=agent.sensors.angles_rad, range=agent.sensors.range_m, fov=agent.sensors.fov_rad
        ),
        comm_radius=agent.comm_radius_m,
    )


def world_info(
    scenario: Scenario,
    *,
    mode: str,
    slots: tuple[AgentSpec, ...] | None = None,
    period_s: float | None = None,
) -> WorldInfo:
    """The ``zenfleet/world/info`` message of ``scenario`` (``slots``: every body, scenario
    slots and dynamic joiners; default the scenario's agents; ``period_s``: the shortest wall
    time between ticks, see :class:`WorldInfo`)."""
    body, sensors = scenario.body, scenario.sensors
    return WorldInfo(
        name=scenario.name,
        size=scenario.world.size_m,
        dt=scenario.world.dt_s,
        mode=mode,
        period_s=period_s,
        comm_cell=scenario.comm_cell_m,
        obstacles=tuple(obstacle.to_dict() for obstacle in scenario.obstacles),
        movers=tuple(mover.to_dict() for mover in scenario.movers),
        fields=tuple(spec.name for spec in scenario.fields),
        defaults={
            "body": body.to_dict(),
            "sensors": {
                "angles": list(sensors.angles_rad),
                "range": sensors.range_m,
                "fov": sensors.fov_rad,
            },
            "border": scenario.world.border,
        },
        agents={agent.id: _slot(agent) for agent in (scenario.agents if slots is None else slots)},
    )
