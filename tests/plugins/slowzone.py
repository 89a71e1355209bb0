"""A user layer that lives outside the package, for the tests of ``--layer module:Class``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from zenfleet_agent.user_layers.contract import (
    LayerCommandError,
    LayerContext,
    LayerInput,
    MotionRequest,
    UserLayer,
)


class SlowZone(UserLayer):
    """Halves the speed, counts its steps, logs every 10th, answers ``ping``."""

    name: ClassVar[str] = "slowzone"

    def __init__(self) -> None:
        self.steps = 0
        self.scale = 0.5

    def step(self, inp: LayerInput, ctx: LayerContext) -> MotionRequest:
        self.steps += 1
        if self.steps % 10 == 1:
            ctx.log("tick", {"steps": self.steps, "x": inp.pose[0]})
        return MotionRequest(speed_scale=self.scale, reason="slow zone")

    def command(self, verb: str, args: Mapping[str, Any], ctx: LayerContext) -> dict[str, Any]:
        if verb == "ping":
            return {"pong": self.steps}
        if verb == "configure":
            self.scale = float(args.get("scale", self.scale))
            return {"scale": self.scale}
        raise LayerCommandError(f"slowzone: unknown verb {verb!r}")

    def status(self) -> dict[str, Any]:
        return {"steps": self.steps, "scale": self.scale}


class Wave(UserLayer):
    """Found through an entry point of a test distribution (see the test)."""

    name: ClassVar[str] = "wave"

    def command(self, verb: str, args: Mapping[str, Any], ctx: LayerContext) -> dict[str, Any]:
        return {"waved": verb}

    def status(self) -> dict[str, Any]:
        return {"hello": True}


class Broken(UserLayer):
    """Raises in step: the agent must hold still, report it, and survive."""

    name: ClassVar[str] = "broken"

    def step(self, inp: LayerInput, ctx: LayerContext) -> MotionRequest:
        raise RuntimeError("boom")


class Echo(UserLayer):
    """Answers a ``ping`` message with a ``pong`` to the agent named in ``from``."""

    name: ClassVar[str] = "echo"

    def on_message(self, subject: str, data: Mapping[str, Any], ctx: LayerContext) -> None:
        sender = data.get("from")
        if subject == "ping" and isinstance(sender, str):
            ctx.send(sender, "pong", {"n": data.get("n")})
