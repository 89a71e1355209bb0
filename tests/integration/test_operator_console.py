"""The console, driven headless with Textual's pilot against real router, world and agents."""

from __future__ import annotations

import asyncio
import random
import time
from collections.abc import Callable

import pytest
from textual.pilot import Pilot
from textual.widgets import DataTable, Static

from fleet_harness import Fleet, wait_until
from operator_harness import client_of, start_fleet
from zenfleet_operator.console import CommandLine, OperatorConsole
from zenfleet_operator.grammar import AGENT_VERBS
from zenfleet_protocol import keys
from zenfleet_protocol.messages import STATUSES
from zenfleet_protocol.process import StopFlag

pytestmark = pytest.mark.integration


async def _until(
    pilot: Pilot[None], check: Callable[[], bool], what: str, timeout_s: float
) -> None:
    deadline = time.monotonic() + timeout_s
    while not check():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")
        await pilot.pause(0.1)


async def _type(pilot: Pilot[None], line: str) -> None:
    await pilot.press(*line)
    await pilot.press("enter")


def test_console_fills_the_table_sends_goto_and_shows_bad_input_inline(fleet: Fleet) -> None:
    start_fleet(fleet, ("a1", "a2"))
    with client_of(fleet) as client:
        app = OperatorConsole(client, ack_timeout_s=5.0)

        async def drive() -> None:
            async with app.run_test(size=(160, 48)) as pilot:
                table = app.query_one("#fleet", DataTable)

                def rows() -> set[str]:
                    return {str(key.value) for key in table.rows}

                await _until(pilot, lambda: rows() == {"a1", "a2"}, "both agents' rows", 60)
                await _until(
                    pilot,
                    lambda: all(v.state is not None for v in client.view.live()),
                    "both agents' states",
                    60,
                )
                assert fleet.probe is not None
                operators = fleet.probe.watch_liveliness(keys.ALL_ALIVE_OPERATORS)
                wait_until(
                    operators,
                    lambda samples: any(
                        str(x.key_expr) == keys.alive_operator("test-operator") for x in samples
                    ),
                    timeout_s=30,
                    what="the operator's liveliness token",
                )
                command = app.query_one(CommandLine)
                await pilot.press(*"sto")
                await pilot.press("tab")
                assert command.value == "stop "
                await pilot.press(*"a")
                await pilot.press("tab")
                assert command.value == "stop a"  # a1, a2 and all share only the "a"
                command.value = ""
                row = table.get_row("a1")
                assert row[0] == "a1" and row[1] in STATUSES

                await _type(pilot, "goto a1 2.5 2")
                await _until(
                    pilot,
                    lambda: any(line.startswith("> goto a1 2.5 2 → a1: ok") for line in app.lines),
                    "the goto ack",
                    30,
                )

                def goal_reached_agent() -> bool:
                    state = client.view.agents["a1"].state
                    return state is not None and state.goal == (2.5, 2.0)

                await _until(pilot, goal_reached_agent, "a1 to report the new goal", 30)
                await _until(
                    pilot, lambda: "2.50 2.00" in table.get_row("a1")[3], "the goal cell", 10
                )

                await _type(pilot, "goto a1 x 2")
                await _until(pilot, lambda: app.last_error is not None, "the error line", 10)
                assert app.last_error == "bad number 'x' for X"
                # A refused command is one line in the events pane, nothing twice.
                assert app.lines[-1] == "> goto a1 x 2 → error: bad number 'x' for X"
                assert sum("bad number" in line for line in app.lines) == 1
                assert str(app.query_one("#message", Static).render()) == ""

                await _type(pilot, "teleport a1")
                await _until(
                    pilot,
                    lambda: (app.last_error or "").startswith("unknown verb 'teleport'"),
                    "the unknown-verb error",
                    10,
                )
                await _type(pilot, "stop zz9")
                await _until(
                    pilot,
                    lambda: "unknown agent 'zz9'" in (app.last_error or ""),
                    "the unknown-agent error",
                    30,
                )
                await _type(pilot, "world pause")
                await _until(
                    pilot,
                    lambda: any(line.startswith("> world pause → world: ok") for line in app.lines),
                    "the world's ack",
                    30,
                )
                await _type(pilot, "world resume")
                await _type(pilot, "world explode")
                await _until(
                    pilot,
                    lambda: (app.last_error or "").startswith("usage: world"),
                    "the world usage error",
                    10,
                )
                await _type(pilot, "goto all 4 3")
                await _until(
                    pilot,
                    lambda: any(
                        line.startswith("> goto all 4 3 → ok: 2 agents; warning: 2 agents (a1, a2)")
                        for line in app.lines
                    ),
                    "the goto's warning of one point for two bodies",
                    30,
                )
                await _type(pilot, "logs a1 999999999")
                await _until(
                    pilot,
                    lambda: any(
                        line.startswith("a1: no records from seq 999999999") for line in app.lines
                    ),
                    "why logs showed nothing",
                    30,
                )
                await _type(pilot, "stop zz9")
                await _until(
                    pilot,
                    lambda: "unknown agent 'zz9'" in (app.last_error or ""),
                    "the unknown-agent error again",
                    30,
                )
                # history: up brings back the last line
                await pilot.press("up")
                assert command.value == "stop zz9"
                assert app.is_running

        asyncio.run(drive())


def _garbage_lines(rng: random.Random, count: int) -> list[str]:
    """Command lines a careless operator could type: real verbs with broken arguments."""
    verbs = [*AGENT_VERBS, "logs", "fleet", "help", "clear", "world", "goto", "x", "", "'"]
    words = [
        "a1",
        "all",
        "a*",
        "zz",
        "a/b",
        "[",
        "*",
        "nan",
        "inf",
        "-1e999",
        "1e308",
        "3",
        "-2.5",
        "oa",
        "drive",
        "wings",
        "open",
        "close",
        "{",
        '{"a": 1}',
        "[1]",
        "'unbalanced",
        '"',
        "é∂",
        "x" * 300,
        "0x10",
        "true",
        "--json",
        "-h",
    ]
    lines = []
    for _ in range(count):
        n = rng.randrange(0, 6)
        lines.append(" ".join([rng.choice(verbs), *(rng.choice(words) for _ in range(n))]))
    return lines


def test_random_command_lines_never_crash_the_console(fleet: Fleet) -> None:
    start_fleet(fleet, ("a1",))
    lines = _garbage_lines(random.Random(20261214), 60)
    with client_of(fleet) as client:
        app = OperatorConsole(client, ack_timeout_s=0.5)

        async def drive() -> None:
            async with app.run_test(size=(120, 40)) as pilot:
                command = app.query_one(CommandLine)
                for line in lines:
                    command.value = line
                    await pilot.press("enter")
                await app.workers.wait_for_complete()
                await pilot.pause(0.2)
                assert app.is_running
                assert app.last_error is not None  # the garbage was refused, inline

        asyncio.run(drive())
        # A poll that comes after the widgets are gone (the app closing: a make test run once
        # failed with NoMatches from the timer's tick) does nothing.
        app.refresh_fleet()
    assert app.return_code in (None, 0)


def test_a_stop_signal_quits_the_console(fleet: Fleet) -> None:
    # SIGTERM / SIGINT set the operator's StopFlag (stop_on_signals); the console ignored it,
    # so a console left in a lost session had to be SIGKILLed, its token up until then.
    start_fleet(fleet, ("a1",))
    with client_of(fleet) as client:
        stop = StopFlag()
        app = OperatorConsole(client, ack_timeout_s=0.5, stop=stop)

        async def drive() -> None:
            async with app.run_test(size=(120, 40)) as pilot:
                await _until(pilot, lambda: app.is_running, "the console", 30)
                stop.set("received SIGTERM")
                await _until(pilot, lambda: not app.is_running, "the console to quit", 10)

        asyncio.run(drive())
