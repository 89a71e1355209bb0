"""Layer 3 and the operator-controlled part of the agent: what commands change (pure).

:class:`Control` is everything a Layer-6 command can change and everything the agent must
remember across a crash: the operator's goal and tolerance, whether it runs (``stop`` /
``start``), the Layer-3 enables (paper §3.5: ``drive`` — may the motors move; ``dtg`` — drive
toward the goal; ``oa`` — obstacle avoidance) and the whitelisted settings of ``set``. It is
persisted as a snapshot in memory with every change and restored on restart.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Final

from zenfleet_protocol.messages import LAYERS, Command, Enables


class CommandError(Exception):
    """A command the agent refuses; the message is the reply's one-line ``error``."""


@dataclass(frozen=True, slots=True)
class Setting:
    """A parameter ``set {name, value}`` may change: type, closed range, unit and meaning."""

    attr: str
    kind: type[float] | type[int]
    lo: float
    hi: float
    unit: str
    doc: str


#: The whitelist of ``set``: name → setting (docs/design.md §4 ``set {name, value}``).
SETTINGS: Final[dict[str, Setting]] = {
    "goal_tolerance": Setting(
        "goal_tolerance_m", float, 0.01, 10.0, "m", "distance at which the goal counts as reached"
    ),
    "speed_scale": Setting(
        "speed_scale", float, 0.0, 1.0, "", "factor on both wheel references (same arc, slower)"
    ),
    # Up to 10 minutes: a lockstep run may wait that long on its slowest agent (bench
    # --distributed starts its agents with 60 s), and a resumed agent must accept what its
    # --sensor-timeout took (the flag has this range too).
    "sensor_timeout": Setting(
        "sensor_timeout_s", float, 0.05, 600.0, "s", "silence after which the wheels stop"
    ),
    "log_every": Setting(
        "log_every", int, 1, 1_000_000, "packets", "decimation of sensor/state/field records"
    ),
}


@dataclass(frozen=True, slots=True)
class Control:
    """The commanded state of one agent (see the module doc); ``goal`` is (x m, y m)."""

    goal: tuple[float, float] | None = None
    goal_tolerance_m: float = 0.1
    running: bool = True
    enables: Enables = field(default_factory=Enables)
    speed_scale: float = 1.0
    sensor_timeout_s: float = 0.5
    log_every: int = 10

    def set(self, name: str, value: object) -> Control:
        """A copy with whitelisted setting ``name`` = ``value``; CommandError names the problem."""
        setting = SETTINGS.get(name)
        if setting is None:
            raise CommandError(f"unknown setting {name!r:.60} (settable: {', '.join(SETTINGS)})")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise CommandError(f"set {name}: expected a number, got {value!r:.60}")
        if setting.kind is int and not (isinstance(value, int) or float(value).is_integer()):
            raise CommandError(f"set {name}: expected an integer, got {value!r}")
        if not (math.isfinite(value) and setting.lo <= value <= setting.hi):
            unit = f" {setting.unit}" if setting.unit else ""
            raise CommandError(
                f"set {name}: {value!r} is outside [{setting.lo:g}, {setting.hi:g}]{unit}"
            )
        changes: dict[str, Any] = {setting.attr: setting.kind(value)}
        return dataclasses.replace(self, **changes)

    def apply(self, command: Command) -> tuple[Control, dict[str, Any]]:
        """The control after ``command`` (goto, stop, start, enable, disable or set) and the
        reply data; CommandError for any other verb or a refused setting."""
        args = command.args
        match command.verb:
            case "goto":
                tolerance = args.get("tolerance", self.goal_tolerance_m)
                bounds = SETTINGS["goal_tolerance"]
                if not bounds.lo <= tolerance <= bounds.hi:  # the range set accepts
                    raise CommandError(
                        f"goto: tolerance {tolerance:g} is outside [{bounds.lo:g}, {bounds.hi:g}] m"
                    )
                control = dataclasses.replace(
                    self, goal=(args["x"], args["y"]), goal_tolerance_m=tolerance
                )
                # goto does not undo a stop: a stopped robot moves again only on `start`.
                return control, {"goal": [args["x"], args["y"]], "running": control.running}
            case "stop" | "start":
                control = dataclasses.replace(self, running=command.verb == "start")
                return control, {"running": control.running}
            case "enable" | "disable":
                enables = self.enables.with_layer(args["layer"], command.verb == "enable")
                return dataclasses.replace(self, enables=enables), {"enables": enables.to_dict()}
            case "set":
                control = self.set(args["name"], args["value"])
                value = getattr(control, SETTINGS[args["name"]].attr)
                return control, {"name": args["name"], "value": value}
        raise CommandError(f"verb {command.verb!r} does not change the control")

    def settings(self) -> dict[str, float | int]:
        return {name: getattr(self, s.attr) for name, s in SETTINGS.items()}

    def to_dict(self) -> dict[str, Any]:
        return {
            "goal": list(self.goal) if self.goal is not None else None,
            "running": self.running,
            "enables": self.enables.to_dict(),
            **self.settings(),
        }

    @classmethod
    def from_dict(cls, data: object) -> Control:
        """Rebuild a snapshot of :meth:`to_dict`; CommandError if it is not one."""
        if not isinstance(data, dict):
            raise CommandError("control snapshot is not a map")
        control = cls()
        goal = data.get("goal")
        if goal is not None:
            ok = (
                isinstance(goal, list)
                and len(goal) == 2
                and all(isinstance(v, int | float) and not isinstance(v, bool) for v in goal)
                and all(math.isfinite(v) and abs(v) <= 1e6 for v in goal)
            )
            if not ok:
                raise CommandError(f"control snapshot: bad goal {goal!r:.60}")
            control = dataclasses.replace(control, goal=(float(goal[0]), float(goal[1])))
        running = data.get("running", True)
        enables = data.get("enables", {})
        if not isinstance(running, bool) or not isinstance(enables, dict):
            raise CommandError("control snapshot: bad running/enables")
        flags = {k: enables.get(k, True) for k in LAYERS}
        if not all(isinstance(v, bool) for v in flags.values()):
            raise CommandError("control snapshot: bad enables")
        control = dataclasses.replace(control, running=running, enables=Enables(**flags))
        for name in SETTINGS:
            if name in data:
                control = control.set(name, data[name])
        return control
