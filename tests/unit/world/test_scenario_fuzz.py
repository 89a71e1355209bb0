"""Any values in a scenario file: it loads, or one line names the file and the key; and what
loads is what the wire carries and the physics can step (the bad-input standard)."""

from __future__ import annotations

import json
import math
from typing import Any

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from zenfleet_protocol.messages import SensorPacket, WorldInfo, WorldState
from zenfleet_world.engine import WorldEngine
from zenfleet_world.info import sensor_packet, world_info
from zenfleet_world.scenario import ScenarioError, parse_scenario

#: A scenario with one of everything; the test overrides some of its values.
BASE: dict[str, Any] = {
    "name": "fuzz",
    "world": {"size": [10.0, 6.0], "dt": 0.05, "duration": 5.0},
    "body": {"radius": 0.2, "wheel_base": 0.3, "max_wheel_speed": 0.5},
    "sensors": {"count": 8, "range": 2.0, "fov_deg": 20.0, "noise": 0.01, "dropout": 0.1},
    "obstacles": [{"type": "circle", "center": [5.0, 3.0], "radius": 0.5}],
    "movers": [{"radius": 0.3, "path": [[2.0, 5.0], [8.0, 5.0]], "speed": 0.3}],
    "agents": [{"id": "a1", "start": [1.0, 1.0, 0.0], "goal": [9.0, 1.0]}],
    "fields": [{"name": "r", "sources": [{"center": [3.0, 3.0], "strength": 1.0, "sigma": 1.0}]}],
}

#: Where a value may be replaced: (table path, key, kind); a number in the path indexes an
#: array; the kind is what a valid value is (most examples draw one, with any numbers in it).
PLACES = [
    (("world",), "size", "vec2"),
    (("world",), "dt", "num"),
    (("world",), "duration", "num"),
    (("body",), "radius", "num"),
    (("body",), "wheel_base", "num"),
    (("body",), "max_wheel_speed", "num"),
    (("sensors",), "count", "int"),
    (("sensors",), "range", "num"),
    (("sensors",), "fov_deg", "num"),
    (("sensors",), "noise", "num"),
    (("sensors",), "dropout", "num"),
    (("obstacles", 0), "center", "vec2"),
    (("obstacles", 0), "radius", "num"),
    (("movers", 0), "radius", "num"),
    (("movers", 0), "speed", "num"),
    (("movers", 0), "path", "path"),
    (("agents", 0), "start", "vec3"),
    (("agents", 0), "goal", "vec2"),
    (("fields", 0), "name", "str"),
    ((), "name", "str"),
]

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.sampled_from([0.0, -0.0, 1e-300, 5e-324, 1e6, 1e6 + 1, 1e308, -1e308, 1e-3, 0.01]),
)
#: Values near the ones that load (the arena is 10 x 6 m), so that many examples do.
PLAUSIBLE = st.floats(min_value=-1.0, max_value=12.0)
ANY_NUMBER = st.one_of(NUMBERS, PLAUSIBLE)
TYPED = {
    "num": ANY_NUMBER,
    "int": st.one_of(st.integers(min_value=-(2**63), max_value=2**63 - 1), st.integers(0, 300)),
    "vec2": st.lists(ANY_NUMBER, min_size=2, max_size=2),
    "vec3": st.lists(ANY_NUMBER, min_size=3, max_size=3),
    "path": st.lists(st.lists(ANY_NUMBER, min_size=2, max_size=2), min_size=1, max_size=4),
    "str": st.text(max_size=300),
}
#: Anything at all, of any type.
VALUES = st.one_of(
    NUMBERS,
    st.booleans(),
    st.text(max_size=300),
    st.lists(NUMBERS, max_size=4),
    st.lists(st.lists(NUMBERS, max_size=3), max_size=3),
)


def _override(place: int) -> st.SearchStrategy[tuple[int, Any]]:
    typed = TYPED[PLACES[place][2]]
    return st.tuples(st.just(place), st.one_of(typed, typed, typed, VALUES))


OVERRIDES = st.lists(st.integers(0, len(PLACES) - 1).flatmap(_override), max_size=3).map(dict)


def _value(value: Any) -> str:
    """TOML for a value: numbers (inf and nan as TOML spells them), strings, bools, arrays."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string: JSON's escapes are TOML's
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_value(v)}" for k, v in value.items()) + " }"
    return "[" + ", ".join(_value(v) for v in value) + "]"


#: BASE's arrays of tables (``[[obstacles]]``); its other lists are values.
TABLE_ARRAYS = ("obstacles", "movers", "agents", "fields")


def _toml(doc: dict[str, Any]) -> str:
    def table(k: str, v: Any) -> bool:
        return isinstance(v, dict) or k in TABLE_ARRAYS

    lines = [f"{k} = {_value(v)}" for k, v in doc.items() if not table(k, v)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines += [f"[{k}]", *(f"{kk} = {_value(vv)}" for kk, vv in v.items())]
        elif k in TABLE_ARRAYS:
            for item in v:
                lines += [f"[[{k}]]", *(f"{kk} = {_value(vv)}" for kk, vv in item.items())]
    return "\n".join(lines) + "\n"


def _with(overrides: dict[int, Any]) -> str:
    doc = json.loads(json.dumps(BASE))
    for place, value in overrides.items():
        path, key, _ = PLACES[place]
        table = doc
        for step in path:
            table = table[step]
        table[key] = value
    return _toml(doc)


@settings(max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(OVERRIDES)
def test_any_values_load_or_give_one_line_and_what_loads_runs(overrides: dict[int, Any]) -> None:
    text = _with(overrides)
    try:
        scenario = parse_scenario(text, source="fuzz.toml")
    except ScenarioError as exc:
        message = str(exc)
        assert message.startswith("fuzz.toml: ") and "\n" not in message
        event("refused")
        return
    event("loaded")
    # What loads is what the agents hear: the world info and the first tick's packets and
    # state decode, and the physics steps the tick.
    WorldInfo.decode(world_info(scenario, mode="realtime").encode())
    engine = WorldEngine(scenario)
    for reading in engine.sense().values():
        packet = sensor_packet(reading, tick=engine.tick, t_s=engine.t_s)
        SensorPacket.decode(packet.encode())
    engine.step({a.id: (0.5, 0.4) for a in scenario.agents})
    state = WorldState(
        tick=engine.tick, t=engine.t_s, agents=engine.poses(), movers=engine.movers(), contacts=()
    )
    WorldState.decode(state.encode())


def test_the_base_scenario_loads() -> None:
    assert parse_scenario(_toml(BASE), source="fuzz.toml").name == "fuzz"
