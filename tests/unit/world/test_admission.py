"""Wheel-command admission: whatever arrives, the gate answers without raising, and only
finite, credible, current commands of known bodies pass."""

from __future__ import annotations

import math

import msgpack
from hypothesis import given, settings
from hypothesis import strategies as st

from zenfleet_protocol import keys
from zenfleet_protocol.messages import WheelCommand
from zenfleet_world.admission import Accepted, Rejected, Repeated, WheelGate

BODIES = frozenset({"a1", "a2"})

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.booleans(),
    st.text(max_size=3),
    st.none(),
)
wheel_maps = st.fixed_dictionaries(
    {
        "v": st.one_of(st.just(1), numbers),
        "tick": st.one_of(st.integers(min_value=-3, max_value=20), numbers),
        "wheels": st.one_of(
            st.lists(numbers, min_size=0, max_size=4),
            st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)).map(list),
            numbers,
        ),
    }
)


def packed(value: object) -> bytes:
    try:
        return msgpack.packb(value, use_bin_type=True)  # type: ignore[no-any-return]
    except (OverflowError, TypeError, ValueError):
        return b"\xc1"


payloads = st.one_of(
    st.binary(max_size=64),
    wheel_maps.map(packed),
    st.builds(
        lambda t, r, left: WheelCommand(tick=t, wheels=(r, left)).encode(),
        st.integers(0, 20),
        st.floats(-200, 200, allow_nan=False),
        st.floats(-200, 200, allow_nan=False),
    ),
    st.one_of(st.none(), st.integers(), st.text(max_size=8)),  # not even bytes
)
senders = st.one_of(
    st.sampled_from(["a1", "a2", "zz", "a1/x", "*", "@ctl", ""]),
    st.text(max_size=10),
)


@settings(max_examples=400, deadline=None)
@given(samples=st.lists(st.tuples(senders, payloads, st.integers(0, 20)), max_size=30))
def test_gate_never_raises_and_only_passes_credible_current_commands(
    samples: list[tuple[str, object, int]],
) -> None:
    gate = WheelGate(absurd_mps=100.0)
    newest: dict[str, int] = {}
    firsts: set[str] = set()
    rejected = 0
    for sender, payload, now in samples:
        key = f"zenfleet/agent/{sender}/wheels"
        verdict = gate.check(key, payload, tick=now, bodies=BODIES)
        if isinstance(verdict, Accepted):
            cmd = verdict.command
            assert verdict.agent_id in BODIES
            assert all(math.isfinite(v) and abs(v) <= 100.0 for v in cmd.wheels)
            assert 0 <= cmd.tick <= now
            assert cmd.tick >= newest.get(verdict.agent_id, -1)
            newest[verdict.agent_id] = cmd.tick
        else:
            assert isinstance(verdict, Rejected)
            assert verdict.reason and "\n" not in verdict.reason
            assert verdict.first == (verdict.sender not in firsts)
            firsts.add(verdict.sender)
            rejected += 1
    assert gate.total == rejected


def test_each_kind_of_bad_input_is_rejected_with_its_reason() -> None:
    gate = WheelGate(absurd_mps=100.0)
    key = keys.agent_wheels("a1")

    def reason(payload: object, *, tick: int = 5, key: str = key, exact: bool = False) -> str:
        verdict = gate.check(key, payload, tick=tick, bodies=BODIES, exact_tick=exact)
        assert isinstance(verdict, Rejected), verdict
        return verdict.reason

    nan = packed({"v": 1, "tick": 1, "wheels": [math.nan, 0.0]})
    assert "wheels" in reason(nan)
    assert "wheels" in reason(packed({"v": 1, "tick": 1, "wheels": [math.inf, 0.0]}))
    assert "wheels" in reason(packed({"v": 1, "tick": 1, "wheels": [0.1]}))
    assert "wheels" in reason(packed({"v": 1, "tick": 1, "wheels": ["fast", 0.1]}))
    assert "absurd" in reason(WheelCommand(tick=1, wheels=(500.0, 0.0)).encode())
    assert "future" in reason(WheelCommand(tick=9, wheels=(0.1, 0.1)).encode())
    assert "no body" in reason(
        WheelCommand(tick=1, wheels=(0.1, 0.1)).encode(), key=keys.agent_wheels("zz")
    )
    assert "bad key" in reason(b"", key="zenfleet/agent/a b/wheels")
    assert "not bytes" in reason(None)
    assert reason(b"\x00\xff garbage")
    ok = gate.check(key, WheelCommand(tick=4, wheels=(0.2, 0.1)).encode(), tick=5, bodies=BODIES)
    assert isinstance(ok, Accepted) and ok.command.wheels == (0.2, 0.1)
    assert "stale tick 3" in reason(WheelCommand(tick=3, wheels=(0.1, 0.1)).encode())
    assert "waiting for tick 5" in reason(
        WheelCommand(tick=4, wheels=(0.1, 0.1)).encode(), exact=True
    )
    five = WheelCommand(tick=5, wheels=(0.3, 0.3)).encode()
    first = gate.check(key, five, tick=5, bodies=BODIES, exact_tick=True)
    assert isinstance(first, Accepted)
    assert "second command for tick 5" in reason(
        WheelCommand(tick=5, wheels=(0.0, 0.0)).encode(), exact=True
    )
    assert gate.counts["a1"] == 11 and gate.counts["zz"] == 1
    gate.forget("a1")
    again = gate.check(key, WheelCommand(tick=0, wheels=(0.0, 0.0)).encode(), tick=5, bodies=BODIES)
    assert isinstance(again, Accepted)


def test_in_lockstep_an_answer_sent_again_is_a_repeat_neither_applied_nor_counted() -> None:
    # A lockstep world resends a tick it waits on; each agent answers it again, and an answer
    # to the resend may arrive after the step (then for the tick before).
    gate = WheelGate()
    key = keys.agent_wheels("a1")
    five = WheelCommand(tick=5, wheels=(0.3, 0.2)).encode()

    def check(payload: bytes, tick: int) -> object:
        return gate.check(key, payload, tick=tick, bodies=BODIES, exact_tick=True)

    assert isinstance(check(five, 5), Accepted)
    assert check(five, 5) == Repeated("a1")
    assert check(five, 6) == Repeated("a1")  # crossed the step
    assert isinstance(check(WheelCommand(tick=5, wheels=(0.0, 0.0)).encode(), 5), Rejected)
    assert isinstance(check(WheelCommand(tick=5, wheels=(0.3, 0.2)).encode(), 6), Repeated)
    assert isinstance(check(WheelCommand(tick=6, wheels=(0.3, 0.2)).encode(), 6), Accepted)
    assert gate.counts["a1"] == 1
    gate.reset()
    assert isinstance(check(five, 5), Accepted)  # after a reset, the first answer again
