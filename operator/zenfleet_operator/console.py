"""``zenfleet operator``: the interactive full-screen console (Textual).

A live fleet table (id, status, pose, goal, enables, controller, seconds since last heard), an
events pane and a command line with history (up/down) and completion (tab; a grey suggestion
is accepted with →). The Zenoh callbacks only fill the client's inboxes; a timer polls them on
the UI thread. Commands run in worker threads so a slow agent never freezes the screen, and
every error — bad input, no reply, a lost router — is shown inline, never raised.
"""

from __future__ import annotations

import shlex
from collections.abc import Callable
from typing import ClassVar, Final

from rich.text import Text
from textual.app import App, ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Vertical
from textual.css.query import NoMatches
from textual.suggester import Suggester
from textual.widgets import DataTable, Footer, Header, Input, RichLog, Static

from zenfleet_operator.client import ClientError, EventUpdate, FleetClient
from zenfleet_operator.completion import CONSOLE_VERBS, WORLD_VERBS, complete
from zenfleet_operator.goals import goto_warnings
from zenfleet_operator.grammar import (
    AGENT_VERBS,
    AgentRequest,
    GrammarError,
    parse_agent_command,
    unknown_verb,
)
from zenfleet_operator.render import (
    FLEET_COLUMNS,
    ack_line,
    event_line,
    fleet_row,
    log_line,
    no_records_line,
    result_text,
)
from zenfleet_protocol.messages import LogRecord
from zenfleet_protocol.process import StopFlag

POLL_S: Final = 0.2
#: How often the console looks whether a signal asked it to stop (s).
STOP_POLL_S: Final = 0.1
LOG_LINES_SHOWN: Final = 50
#: Fixed widths of the fleet table's columns (cells), so a growing value is never cut.
COLUMN_WIDTHS: Final = (14, 16, 22, 14, 16, 12, 10)


def console_verbs() -> tuple[str, ...]:
    """Every verb the console understands."""
    return tuple(sorted({*AGENT_VERBS, *CONSOLE_VERBS}))


class _Completer(Suggester):
    def __init__(self, app: OperatorConsole) -> None:
        super().__init__(use_cache=False, case_sensitive=True)
        self._app = app

    async def get_suggestion(self, value: str) -> str | None:
        completed = self._app.complete(value)
        return completed.rstrip() if completed.rstrip() != value.rstrip() else None


class CommandLine(Input):
    """The command input with a history (up/down) and tab completion."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("up", "history(-1)", "previous", show=False),
        Binding("down", "history(1)", "next", show=False),
        Binding("tab", "complete", "complete", show=False, priority=True),
    ]

    def __init__(self, app: OperatorConsole) -> None:
        super().__init__(
            placeholder="command — e.g. goto a1 3 4, stop all, help",
            id="command",
            suggester=_Completer(app),
        )
        self._owner = app
        self.history: list[str] = []
        self._cursor = 0

    def remember(self, line: str) -> None:
        if line and (not self.history or self.history[-1] != line):
            self.history.append(line)
        self._cursor = len(self.history)

    def action_history(self, step: int) -> None:
        if not self.history:
            return
        self._cursor = max(0, min(len(self.history), self._cursor + step))
        self.value = self.history[self._cursor] if self._cursor < len(self.history) else ""
        self.cursor_position = len(self.value)

    def action_complete(self) -> None:
        self.value = self._owner.complete(self.value)
        self.cursor_position = len(self.value)


class OperatorConsole(App[None]):
    """The console app; ``client`` must stay open while it runs."""

    TITLE = "zenfleet operator"
    CSS = """
    #fleet { height: 2fr; }
    #events { height: 1fr; border-top: solid $primary; }
    #message { height: 1; }
    """
    BINDINGS: ClassVar[list[BindingType]] = [Binding("ctrl+q", "quit", "quit")]

    def __init__(
        self,
        client: FleetClient,
        *,
        ack_timeout_s: float = 2.0,
        poll_s: float = POLL_S,
        stop: StopFlag | None = None,
    ) -> None:
        super().__init__()
        self.client = client
        self.stop = stop  # set by SIGTERM / SIGINT (stop_on_signals): the console then quits
        self.ack_timeout_s = ack_timeout_s
        self.poll_s = poll_s
        self.verbs = console_verbs()
        #: Every line shown in the events pane (the pane itself only renders).
        self.lines: list[str] = []
        self.last_error: str | None = None
        self._command = ""  # the line whose outcome is shown next
        self._rows: dict[str, tuple[str, ...]] = {}

    def compose(self) -> ComposeResult:
        yield Header()
        with Vertical():
            yield DataTable(id="fleet", cursor_type="row", zebra_stripes=True)
            yield RichLog(id="events", max_lines=2000, wrap=False)
            yield Static("", id="message")
            yield CommandLine(self)
        yield Footer()

    def _quit_when_stopped(self) -> None:
        if self.stop is not None and self.stop.is_set():
            self.exit()

    def on_mount(self) -> None:
        table = self.query_one("#fleet", DataTable)
        for column, width in zip(FLEET_COLUMNS, COLUMN_WIDTHS, strict=True):
            table.add_column(column, key=column, width=width)
        self.set_interval(self.poll_s, self.refresh_fleet)
        if self.stop is not None:
            self.set_interval(STOP_POLL_S, self._quit_when_stopped)
        self.query_one(CommandLine).focus()
        self.say(f"connected as operator {self.client.name}; type help for the verbs")

    # -- the live part ------------------------------------------------------------------------

    def refresh_fleet(self) -> None:
        """Poll the client's inboxes and update the table and the events pane."""
        try:
            table = self.query_one("#fleet", DataTable)
        except NoMatches:  # the app is closing: its widgets go before its timers stop
            return
        try:
            updates = self.client.poll()
        except Exception as exc:  # never let the timer die: show it
            self.show_error(f"polling failed: {exc}")
            return
        for update in updates:
            if isinstance(update, EventUpdate):
                self.say(event_line(update.agent_id, update.event))
        now = self.client.now_s()
        for view in self.client.view.all():
            row = fleet_row(view, now)
            old = self._rows.get(view.id)
            if old is None:
                table.add_row(*row, key=view.id)
            else:  # only the cells that changed: a big fleet stays cheap to redraw
                for column, value, before in zip(FLEET_COLUMNS, row, old, strict=True):
                    if value != before:
                        table.update_cell(view.id, column, value)
            self._rows[view.id] = row
        self.sub_title = f"{len(self.client.view.live_ids())} agents live"

    def say(self, line: str, *, style: str = "") -> None:
        self.lines.append(line)
        self.query_one("#events", RichLog).write(Text(line, style=style))

    def show_error(self, message: str, *, command: str | None = None) -> None:
        """An error once, in the events pane, after the command it belongs to (default: the
        one being run now)."""
        self.last_error = message
        self.show_info("")
        line = self._command if command is None else command
        self.say(f"> {line} → error: {message}" if line else f"error: {message}", style="red")

    def finish(self, command: str, text: str, *, ok: bool) -> None:
        """A command's outcome: one line in the events pane, its command then ``text``."""
        if not ok:
            self.show_error(text, command=command)
            return
        self.show_info("")
        self.say(f"> {command} → {text}", style="green")

    def show_info(self, message: str) -> None:
        """The line under the events: what is going on now (cleared when a command ends)."""
        self.query_one("#message", Static).update(Text(message))

    def complete(self, line: str) -> str:
        return complete(line, self.client.view.live_ids(), verbs=self.verbs)

    # -- commands -----------------------------------------------------------------------------

    def on_input_submitted(self, event: Input.Submitted) -> None:
        line = event.value.strip()
        command_line = self.query_one(CommandLine)
        command_line.value = ""
        command_line.remember(line)
        if line:
            self.execute(line)

    def execute(self, line: str) -> None:
        """Run one command line: its outcome, or why it was refused, is one line in the
        events pane (every failure goes through :meth:`show_error`)."""
        self._command = line
        try:
            words = shlex.split(line)
        except ValueError as exc:
            self.show_error(f"cannot split the line: {exc}")
            return
        if not words:
            return
        verb, rest = words[0], words[1:]
        if verb in ("quit", "exit"):
            self.exit()
        elif verb == "help":
            self._help()
        elif verb == "clear":
            self.query_one("#events", RichLog).clear()
        elif verb == "fleet":
            self._fleet()
        elif verb == "logs":
            self._logs(rest)
        elif verb == "world":
            if len(rest) != 1 or rest[0] not in WORLD_VERBS:
                self.show_error(f"usage: world {'|'.join(WORLD_VERBS)}")
                return
            self.run_worker(lambda: self._world(rest[0], line), thread=True, group="commands")
        elif verb in AGENT_VERBS:
            try:
                request = parse_agent_command(verb, rest)
            except GrammarError as exc:
                self.show_error(str(exc))
                return
            self.show_info(f"{line}: sending {verb} to {request.target} …")
            self.run_worker(lambda: self._send(request, line), thread=True, group="commands")
        else:
            self.show_error(unknown_verb(verb, self.verbs))

    def _help(self) -> None:
        self.say(f"> {self._command}", style="bold")
        for spec in AGENT_VERBS.values():
            self.say(f"  {spec.usage}")
        for usage in CONSOLE_VERBS.values():
            self.say(f"  {usage}")
        self.say("  TARGET: an agent id, a glob such as a*, or all; ↑/↓ history, tab completes")

    def _fleet(self) -> None:
        live = self.client.view.live_ids()
        self.finish(self._command, f"{len(live)} agents live: {', '.join(live) or 'none'}", ok=True)

    def _in_worker(self, command: str, work: Callable[[], tuple[str, bool]]) -> None:
        """Run ``work`` (a query; the UI only via call_from_thread) and show its outcome."""
        try:
            text, ok = work()
        except (ClientError, ValueError) as exc:
            text, ok = str(exc), False
        except Exception as exc:
            text, ok = f"{command.split(maxsplit=1)[0]} failed: {exc}", False
        self.call_from_thread(self.finish, command, text, ok=ok)

    def _send(self, request: AgentRequest, command: str) -> None:
        def work() -> tuple[str, bool]:
            result = self.client.command(
                request.target,
                request.command.verb,
                request.command.args,
                timeout_s=self.ack_timeout_s,
            )
            warnings = goto_warnings(
                result.verb, result.acked_ids(), request.command.args, self.client.world_info
            )
            return "; ".join([result_text(result), *(f"warning: {w}" for w in warnings)]), (
                result.ok
            )

        self._in_worker(command, work)

    def _world(self, verb: str, command: str) -> None:
        def work() -> tuple[str, bool]:
            ack = self.client.world(verb, timeout_s=self.ack_timeout_s)
            return (ack_line(ack) if ack.ok else f"world {ack.verb}: {ack.error}"), ack.ok

        self._in_worker(command, work)

    def _logs(self, words: list[str]) -> None:
        if not 1 <= len(words) <= 2:
            self.show_error("usage: logs ID [SINCE]")
            return
        agent_id = words[0]
        try:
            since = int(words[1]) if len(words) > 1 else None
        except ValueError:
            self.show_error(f"bad sequence number {words[1][:40]!r} for SINCE")
            return
        if since is not None and since < 0:
            self.show_error("SINCE must be >= 0")
            return
        command = self._command
        self.run_worker(
            lambda: self._fetch_logs(agent_id, since, command), thread=True, group="logs"
        )

    def _fetch_logs(self, agent_id: str, since: int | None, command: str) -> None:
        oldest, end = None, since or 0
        try:
            records: list[LogRecord] = []
            for page in self.client.iter_log(agent_id, since=since or 0):
                oldest, end = page.oldest, page.next
                records.extend(page.records)
                if since is None:
                    records = records[-LOG_LINES_SHOWN:]
        except (ClientError, ValueError) as exc:
            self.call_from_thread(self.finish, command, str(exc), ok=False)
            return
        except Exception as exc:
            self.call_from_thread(self.finish, command, f"logs failed: {exc}", ok=False)
            return
        lines = [f"{agent_id} {log_line(r)}" for r in records[-LOG_LINES_SHOWN:]]
        if not lines:
            lines = [no_records_line(agent_id, since or 0, oldest, end)]

        def show() -> None:
            self.say(f"> {command}", style="bold")
            for line in lines:
                self.say(line)

        self.call_from_thread(show)
