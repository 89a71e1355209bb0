"""Finding user layers by name: a registry that rejects duplicates, fed by entry points.

``zenfleet agent --layer SPEC`` takes either a registered name (``gripper``) or an import path
``module:Class``; either may be followed by ``=JSON``, a map passed to the layer's
``configure`` command at start. Names come from the entry-point group ``zenfleet.layers``
(the built-ins register there through pyproject.toml, and so can any installed package) and
from the ``name`` attribute of classes loaded by import path.
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from zenfleet_agent.user_layers.contract import NAME_PATTERN, UserLayer

ENTRY_POINT_GROUP = "zenfleet.layers"

LayerFactory = Callable[[], UserLayer]


class LayerLoadError(Exception):
    """A layer spec that cannot be resolved, imported or built; one readable line."""


class LayerRegistry:
    """Layer classes by name; registering a name twice is an error."""

    def __init__(self) -> None:
        self._classes: dict[str, type[UserLayer]] = {}
        self._origins: dict[str, str] = {}

    def register(self, cls: type[UserLayer], *, origin: str) -> None:
        """Add ``cls`` under ``cls.name``; LayerLoadError if the name is bad or taken."""
        if not (isinstance(cls, type) and issubclass(cls, UserLayer)):
            raise LayerLoadError(f"{origin}: {cls!r} is not a UserLayer subclass")
        name = cls.name
        if not isinstance(name, str) or NAME_PATTERN.fullmatch(name) is None:
            raise LayerLoadError(f"{origin}: layer name {name!r} must be a lower-case word")
        if self._classes.get(name) is cls:  # the same class again (entry point and import path)
            return
        taken = self._origins.get(name)
        if taken is not None:
            raise LayerLoadError(f"layer name {name!r} of {origin} is already taken by {taken}")
        self._classes[name] = cls
        self._origins[name] = origin

    def names(self) -> tuple[str, ...]:
        return tuple(sorted(self._classes))

    def get(self, name: str) -> type[UserLayer]:
        cls = self._classes.get(name)
        if cls is None:
            known = ", ".join(self.names()) or "none"
            raise LayerLoadError(
                f"unknown layer {name!r} (registered: {known}; or use module:Class)"
            )
        return cls


def discover(eps: Iterable[EntryPoint] | None = None) -> LayerRegistry:
    """A registry of every layer in the entry-point group ``zenfleet.layers``."""
    registry = LayerRegistry()
    seen: set[tuple[str, str]] = set()
    for ep in entry_points(group=ENTRY_POINT_GROUP) if eps is None else eps:
        if (ep.name, ep.value) in seen:  # the same distribution seen twice on sys.path
            continue
        seen.add((ep.name, ep.value))
        origin = f"entry point {ep.name!r} ({ep.value})"
        try:
            cls = ep.load()
        except Exception as exc:  # a broken plugin must not take the agent down silently
            raise LayerLoadError(f"{origin}: cannot load: {type(exc).__name__}: {exc}") from None
        if getattr(cls, "name", None) != ep.name:
            raise LayerLoadError(f"{origin}: class name attribute is {cls.name!r}, not {ep.name!r}")
        registry.register(cls, origin=origin)
    return registry


@dataclass(frozen=True, slots=True)
class LayerSpec:
    """A parsed ``--layer`` value: the layer class and its start-up ``configure`` arguments."""

    cls: type[UserLayer]
    config: dict[str, Any] | None


def _import(path: str) -> type[UserLayer]:
    module_name, _, attr = path.partition(":")
    if not module_name or not attr:
        raise LayerLoadError(f"layer {path!r}: expected module:Class")
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:
        raise LayerLoadError(f"layer {path!r}: cannot import {module_name!r}: {exc}") from None
    cls = getattr(module, attr, None)
    if cls is None:
        raise LayerLoadError(f"layer {path!r}: module {module_name!r} has no {attr!r}")
    if not (isinstance(cls, type) and issubclass(cls, UserLayer)):
        raise LayerLoadError(f"layer {path!r}: {attr!r} is not a UserLayer subclass")
    return cls


def resolve(specs: Iterable[str], registry: LayerRegistry) -> list[LayerSpec]:
    """Resolve ``--layer`` values in order; imported classes join ``registry`` (duplicates and
    a layer given twice are errors)."""
    out: list[LayerSpec] = []
    used: set[str] = set()
    for spec in specs:
        target, sep, raw = spec.partition("=")
        config: dict[str, Any] | None = None
        if sep:
            try:
                parsed = json.loads(raw)
            except ValueError as exc:
                raise LayerLoadError(f"layer {target!r}: config is not JSON ({exc})") from None
            if not isinstance(parsed, dict):
                raise LayerLoadError(f"layer {target!r}: config must be a JSON map")
            config = parsed
        if ":" in target:
            cls = _import(target)
            registry.register(cls, origin=target)
        else:
            cls = registry.get(target)
        if cls.name in used:
            raise LayerLoadError(f"layer {cls.name!r} is given twice")
        used.add(cls.name)
        out.append(LayerSpec(cls, config))
    return out
