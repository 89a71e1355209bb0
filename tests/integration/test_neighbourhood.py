"""Neighbours by neighbourhood, over real processes: agents hear the near states of the cells
around them and nothing from far away, a pair driving across many cell borders hears each
other at every tick, and the lockstep run with the radius in force is the in-process run, bit
for bit."""

from __future__ import annotations

from pathlib import Path

import pytest
import zenoh

from fleet_harness import Fleet, wait_until
from lockstep_harness import Ticks
from zenfleet_protocol import keys
from zenfleet_protocol.messages import AgentState

pytestmark = pytest.mark.integration

#: Three clusters of nine idle agents, 20 m apart, and a pair driving side by side along a lane
#: 12 m from all of them, across ten cell borders (2.5 m cells) at 1 m/s: 29 agents, and
#: nothing of one group is ever within reach of another (the coverage's cells reach at most
#: ~9 m).
CLUSTER = [(x + 0.0, y + 0.0) for x in (3, 4.3, 5.6) for y in (3, 4.3, 5.6)]
CLUSTERS = {"a": 0.0, "b": 22.5, "c": 45.0}  # name -> x offset (m)
TICKS = 560


def scenario(path: Path) -> Path:
    lines = [
        'name = "neighbourhood"',
        "[world]",
        "size = [60.0, 24.0]",
        "duration = 60.0",
    ]
    for prefix, dx in CLUSTERS.items():
        for i, (x, y) in enumerate(CLUSTER, start=1):
            lines += ["[[agents]]", f'id = "{prefix}{i}"', f"start = [{x + dx}, {y}, 0.0]"]
    for agent_id, y in (("p1", 18.0), ("p2", 19.2)):
        lines += [
            "[[agents]]",
            f'id = "{agent_id}"',
            f"start = [2.0, {y}, 0.0]",
            f"goal = [30.0, {y}]",
            "body = { max_wheel_speed = 1.2 }",
        ]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_far_agents_hear_nothing_of_each_other_and_a_pair_never_loses_its_neighbour(
    fleet: Fleet,
) -> None:
    file = scenario(fleet.tmp / "neighbourhood.toml")
    ids = [f"{p}{i}" for p in CLUSTERS for i in range(1, len(CLUSTER) + 1)] + ["p1", "p2"]
    fleet.start_router()
    probe = fleet.open_probe()
    world_states = probe.watch(keys.WORLD_STATE)
    agent_states = probe.watch(keys.ALL_AGENT_STATES)
    world = fleet.start_world(str(file), "--lockstep", "--ticks", str(TICKS))
    for agent_id in ids:
        fleet.start_agent(agent_id)
    ticks = Ticks(world)
    heard: dict[str, dict[int, tuple[int, int]]] = {agent_id: {} for agent_id in ids}

    def fold(samples: list[zenoh.Sample]) -> bool:
        for sample in agent_states.drain():
            state = AgentState.decode(sample.payload.to_bytes())
            if state.comm is not None and state.status != "no-world":
                heard[state.id].setdefault(state.tick, (state.comm.heard, state.comm.near))
        return ticks.reached(TICKS - 1)(samples)

    wait_until(world_states, fold, timeout_s=240, what=f"{TICKS} lockstep ticks")
    # The lockstep run with the 4.5 m radius in force is the in-process run, bit for bit.
    ticks.assert_in_process(str(file), TICKS - 1)
    moved = ticks.got[TICKS - 1].agents["p1"][0] - ticks.got[0].agents["p1"][0]
    assert moved > 20.0  # across eight cell borders or more
    # The pair: from tick 1 on, each counted the other at every tick. A state is counted as
    # heard when it arrives, which may be just before or after the step it serves, so per
    # tick the count of arrivals is 0, 1 or 2 (a world resending a tick while it waits makes
    # a copy): on the whole it is one state of one neighbour a tick.
    span = range(1, TICKS - 1)
    for agent_id in ("p1", "p2"):
        seen = heard[agent_id]
        assert set(span) <= set(seen), f"{agent_id}: states missing"
        assert all(seen[t][1] == 1 for t in span), agent_id
        arrivals = sum(seen[t][0] for t in span) / len(span)
        assert 0.95 <= arrivals <= 1.1 and max(seen[t][0] for t in span) <= 3, agent_id
    # A cluster: its agents hear their own cluster only (8 others a tick), never the other
    # clusters or the pair, whose states are never routed to them.
    for agent_id in ids[:-2]:
        counts = [h for t, (h, _) in heard[agent_id].items() if t in span]
        assert counts and 0.95 * 8 <= sum(counts) / len(counts) <= 1.1 * 8, agent_id
