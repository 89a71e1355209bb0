"""The loaded user layers of one agent, in order: stepping, commands, messages, status (pure).

The stack contains every failure of a layer (see
:class:`~zenfleet_agent.user_layers.contract.UserLayer`):
an exception in ``step`` becomes a hold request and one ``error`` report until the layer
steps cleanly again; one in ``command`` becomes a refused command; an invalid ``status``
becomes ``{error: …}``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

from zenfleet_agent.comms.commands import CommandError
from zenfleet_agent.user_layers.contract import (
    NO_REQUEST,
    LayerCommandError,
    LayerContext,
    LayerInput,
    MotionRequest,
    Outgoing,
    PeerState,
    UserLayer,
    combine,
)
from zenfleet_protocol.messages import AgentState, check_data


def one_line(exc: BaseException) -> str:
    """``Type: first line of the message``, at most 300 characters."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"[:300]


class LayerStack:
    """User layers lowest first, each with its :class:`LayerContext`.

    ``log(kind, data)`` appends a Layer-4 record, ``send`` queues an outgoing message and
    ``error(layer, message)`` reports a failing layer (the runtime makes it an event);
    ``goal_error(x, y)`` says why a point is no goal, or None (:meth:`LayerContext.check_goal`).
    """

    def __init__(
        self,
        layers: Sequence[UserLayer],
        *,
        log: Callable[[str, dict[str, Any]], None],
        send: Callable[[Outgoing], None],
        error: Callable[[str, str], None],
        goal_error: Callable[[float, float], str | None],
    ) -> None:
        names = [layer.name for layer in layers]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate layer names in {names}")
        self.layers = tuple(layers)
        self._contexts = {
            n: LayerContext(n, log=log, send=send, goal_error=goal_error) for n in names
        }
        self._error = error
        self._failing: set[str] = set()
        self._unsnappable: set[str] = set()
        self._peers: dict[str, tuple[AgentState, float]] = {}

    def __bool__(self) -> bool:
        return bool(self.layers)

    def watched_agents(self) -> frozenset[str]:
        watched: set[str] = set()
        for layer in self.layers:
            watched |= layer.watched_agents()
        return frozenset(watched)

    def on_peer_state(self, state: AgentState, now_s: float) -> None:
        self._peers[state.id] = (state, now_s)

    def step(self, base: LayerInput, now_s: float) -> MotionRequest:
        """Step every layer on ``base`` (its ``below`` and ``peers`` are filled in here) and
        return the combined request."""
        peers = {k: PeerState(s, now_s - at) for k, (s, at) in self._peers.items()}
        request = NO_REQUEST
        for layer in self.layers:
            inp = dataclasses.replace(base, below=request, peers=peers)
            try:
                asked = layer.step(inp, self._contexts[layer.name])
                if not isinstance(asked, MotionRequest):
                    raise TypeError(f"step returned {type(asked).__name__}, not MotionRequest")
                self._failing.discard(layer.name)
            except Exception as exc:  # safety first: a failing layer holds the agent still
                if layer.name not in self._failing:
                    self._failing.add(layer.name)
                    self._error(layer.name, one_line(exc))
                asked = MotionRequest(hold=True, reason=f"layer {layer.name} failed")
            request = combine(request, asked)
        return request

    def command(self, name: str, verb: str, args: dict[str, Any]) -> dict[str, Any]:
        """Hand a command to layer ``name``: ``{layer, result}``, or CommandError /
        LayerCommandError with the reason."""
        layer = next((layer for layer in self.layers if layer.name == name), None)
        if layer is None:
            loaded = ", ".join(layer.name for layer in self.layers) or "none"
            raise CommandError(
                f"no layer {name!r:.60} is loaded (loaded: {loaded}; start the agent with "
                f"--layer {name:.60})"
            )
        try:
            result = layer.command(verb, args, self._contexts[name])
            checked = check_data(result, f"layer {name} reply")
        except LayerCommandError:
            raise
        except Exception as exc:  # a user layer's bug is the command's failure, not the agent's
            raise CommandError(f"layer {name!r} failed: {one_line(exc)}") from None
        return {"layer": name, "result": checked}

    def on_message(self, subject: str, data: dict[str, Any]) -> None:
        self._tell_each(lambda layer, ctx: layer.on_message(subject, data, ctx))

    def on_world_reset(self) -> None:
        self._tell_each(lambda layer, ctx: layer.on_world_reset(ctx))

    def _tell_each(self, tell: Callable[[UserLayer, LayerContext], None]) -> None:
        for layer in self.layers:
            try:
                tell(layer, self._contexts[layer.name])
            except Exception as exc:  # a user layer's bug must not stop the agent
                self._error(layer.name, one_line(exc))

    def snapshot(self) -> dict[str, Any]:
        """Each layer's :meth:`~UserLayer.snapshot` that is not None, by name."""
        snap: dict[str, Any] = {}
        for layer in self.layers:
            try:
                data = layer.snapshot()
                if data is not None:
                    snap[layer.name] = check_data(data, f"layer {layer.name} snapshot")
                self._unsnappable.discard(layer.name)
            except Exception as exc:
                if layer.name not in self._unsnappable:  # report once, not every tick
                    self._unsnappable.add(layer.name)
                    self._error(layer.name, f"cannot snapshot: {one_line(exc)}")
        return snap

    def restore(self, snapshot: dict[str, Any]) -> None:
        """Hand each loaded layer its part of a previous run's snapshot."""
        for layer in self.layers:
            data = snapshot.get(layer.name)
            if not isinstance(data, dict):
                continue
            try:
                layer.restore(data)
            except Exception as exc:  # a stale or foreign snapshot: start the layer afresh
                self._error(layer.name, f"cannot restore: {one_line(exc)}")

    def status(self) -> dict[str, Any]:
        status: dict[str, Any] = {}
        for layer in self.layers:
            try:
                status[layer.name] = check_data(layer.status(), f"layer {layer.name} status")
            except Exception as exc:
                status[layer.name] = {"error": one_line(exc)}
        return status
