"""Play a fleet of any size onto the bus from an in-process run: for the monitor's big-fleet tests.

    python tests/fleet_player.py --scenario FILE --connect EP --namespace NS [--rate HZ]
                                 [--ticks N]

A hundred agent processes do not fit a 2-core test machine (their start alone takes minutes,
and every state goes to every agent). The monitor only reads the world's and the agents'
messages, so this one process sends what they would: it runs the scenario in-process (the real
world engine and the real paper controller, as ``zenfleet bench`` does), then, at ``--rate``,
holds the world's and every agent's liveliness token, answers ``world/info`` and publishes each
tick's ``world/state`` and every agent's ``state``, through the protocol's own codec. After the
last tick it goes on publishing it (the fleet at rest) until SIGTERM.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import zenoh

from zenfleet.bench.runner import AgentTrace, RunResult, run_in_process
from zenfleet_protocol import keys
from zenfleet_protocol.bus import BusOptions, add_bus_arguments, serve
from zenfleet_protocol.messages import AgentState, Arbitration, Enables, WorldState
from zenfleet_protocol.process import StopFlag
from zenfleet_world.info import world_info
from zenfleet_world.scenario import load_scenario

READY = "fleet player: playing"


def agent_state(trace: AgentTrace, tick: int, dt_s: float) -> AgentState:
    """``trace``'s state at ``tick`` as the agent would broadcast it."""
    last = min(tick, len(trace.status) - 1)
    a, b, dphi_oa, dphi_dtg, phi_ref, v_ref = (float(v) for v in trace.arb[last])
    x, y, phi = (float(v) for v in trace.poses[tick])
    return AgentState(
        tick=tick,
        t=tick * dt_s,
        id=trace.id,
        pose=(x, y, phi),
        status=trace.status[last],
        goal=trace.goal,
        enables=Enables(oa=trace.oa_enabled),
        arb=Arbitration(A=a, B=b, dphi_oa=dphi_oa, dphi_dtg=dphi_dtg, phi_ref=phi_ref, v_ref=v_ref),
        wheels_ref=(float(trace.wheels[last][0]), float(trace.wheels[last][1])),
        controller="paper",
    )


def world_state(result: RunResult, tick: int) -> WorldState:
    movers = tuple((float(x), float(y), float(r)) for x, y, r in result.movers[tick])
    poses = {
        agent_id: (float(p[0]), float(p[1]), float(p[2]))
        for agent_id, p in ((a, t.poses[tick]) for a, t in result.agents.items())
    }
    return WorldState(tick=tick, t=tick * result.dt_s, agents=poses, movers=movers, contacts=())


def play(result: RunResult, rate_hz: float, bus: BusOptions) -> None:
    info = world_info(result.scenario, mode="realtime").encode()

    def body(session: zenoh.Session, stop: StopFlag) -> None:
        queryable = session.declare_queryable(keys.WORLD_INFO, lambda q: q.reply(q.key_expr, info))
        tokens = [session.liveliness().declare_token(keys.ALIVE_WORLD)]
        tokens += [session.liveliness().declare_token(keys.alive_agent(a)) for a in result.agents]
        world = session.declare_publisher(keys.WORLD_STATE)
        states = {a: session.declare_publisher(keys.agent_state(a)) for a in result.agents}
        print(READY, flush=True)
        started = time.monotonic()
        tick = 0
        while not stop.is_set():
            shown = min(tick, result.ticks)
            for agent_id, trace in result.agents.items():
                states[agent_id].put(agent_state(trace, shown, result.dt_s).encode())
            world.put(world_state(result, shown).encode())
            tick += 1
            stop.wait(max(0.0, started + tick / rate_hz - time.monotonic()))
        queryable.undeclare()
        for token in tokens:
            token.undeclare()

    serve(bus, body)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="fleet_player")
    parser.add_argument("--scenario", type=Path, required=True)
    parser.add_argument("--rate", type=float, default=10.0)
    parser.add_argument("--ticks", type=int, default=400)
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    scenario = load_scenario(str(args.scenario))
    result = run_in_process(scenario, controller="paper", max_ticks=args.ticks)
    play(result, args.rate, BusOptions.from_args(args))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
