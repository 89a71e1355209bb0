"""What the one-shot verbs and the console print: rounded numbers, compact log records."""

from __future__ import annotations

from zenfleet_operator.client import Ack
from zenfleet_operator.render import ack_line, compact, log_line, rounded
from zenfleet_protocol.messages import LogRecord


def test_a_world_status_shows_its_time_rounded() -> None:
    ack = Ack("world", "status", ok=True, data={"t": 317.95000000000005, "tick": 6359})
    assert ack_line(ack) == "world: ok (t=317.95, tick=6359)"
    assert rounded([0.1 + 0.2, {"x": 1 / 3}]) == [0.3, {"x": 0.333333}]


def test_a_sensor_record_is_one_short_line_of_key_values() -> None:
    ranges = [2.0, 1.234567, 0.5, 2.0, *([2.0] * 12)]
    record = LogRecord(
        seq=7,
        tick=3,
        t=0.15000000000000002,
        kind="sensors",
        data={"pose": [1.0, 2.123456, 0.5], "ranges": ranges, "arb": {"A": 0.25}, "ok": True},
    )
    line = log_line(record)
    assert line == (
        "7 tick=3 t=0.150 sensors pose=[1,2.12,0.5] ranges=[2,1.23,0.5,2,… 16 values] "
        "arb.A=0.25 ok=True"
    )
    assert compact({}) == "" and log_line(LogRecord(1, 0, 0.0, "start", {})).endswith("start")
