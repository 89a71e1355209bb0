from __future__ import annotations

import pytest

from zenfleet_agent.comms.commands import SETTINGS, CommandError, Control
from zenfleet_protocol.messages import Enables


def test_set_accepts_whitelisted_values_in_range() -> None:
    control = Control().set("speed_scale", 0.25).set("log_every", 5.0).set("goal_tolerance", 1)
    assert control.speed_scale == 0.25
    assert control.log_every == 5 and isinstance(control.log_every, int)
    assert control.goal_tolerance_m == 1.0 and isinstance(control.goal_tolerance_m, float)
    assert set(control.settings()) == set(SETTINGS)


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("warp", 1, "unknown setting 'warp' (settable: goal_tolerance, speed_scale"),
        ("speed_scale", 1.5, "set speed_scale: 1.5 is outside [0, 1]"),
        ("speed_scale", True, "expected a number, got True"),
        ("speed_scale", "1", "expected a number"),
        ("speed_scale", float("nan"), "outside"),
        ("sensor_timeout", 0.0, "outside [0.05, 600] s"),
        ("sensor_timeout", 601, "outside [0.05, 600] s"),
        ("log_every", 2.5, "expected an integer"),
        ("log_every", 0, "outside"),
    ],
)
def test_set_refuses_with_a_reason(name: str, value: object, message: str) -> None:
    with pytest.raises(CommandError, match=None) as info:
        Control().set(name, value)
    assert message in str(info.value)


def test_snapshot_round_trip_and_bad_snapshots() -> None:
    control = Control(
        goal=(1.5, -2.0),
        running=False,
        enables=Enables(drive=True, dtg=False, oa=False),
        speed_scale=0.3,
        log_every=7,
    )
    assert Control.from_dict(control.to_dict()) == control
    assert Control.from_dict({}) == Control()
    for bad in (
        [],
        {"goal": [1.0]},
        {"goal": [1.0, float("inf")]},
        {"goal": [True, 1.0]},
        {"running": "yes"},
        {"enables": {"oa": 1}},
        {"speed_scale": 9},
    ):
        with pytest.raises(CommandError):
            Control.from_dict(bad)
