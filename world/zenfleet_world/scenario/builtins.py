"""The built-in scenarios, and reading a scenario by name or path."""

from __future__ import annotations

import importlib.resources
from importlib.resources.abc import Traversable
from pathlib import Path

from zenfleet_world.scenario.parser import parse_scenario
from zenfleet_world.scenario.schema import Scenario, ScenarioError

__all__ = ["builtin_scenarios", "load_scenario", "read_scenario"]


def _scenarios_dir() -> Traversable:
    """Where the built-in scenario files live.

    A wheel install ships the repository's ``scenarios/`` inside the package (hatchling
    force-include -> ``zenfleet_world/scenarios``); an editable or source checkout does not, so
    fall back to the repository's top-level ``scenarios/`` folder next to ``world/``.
    """
    packaged = importlib.resources.files("zenfleet_world") / "scenarios"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[3] / "scenarios"


def _builtin_files() -> dict[str, Traversable]:
    folder = _scenarios_dir()
    if not folder.is_dir():
        return {}
    return {
        entry.name.removesuffix(".toml"): entry
        for entry in folder.iterdir()
        if entry.name.endswith(".toml") and entry.is_file()
    }


def builtin_scenarios() -> list[tuple[str, str]]:
    """``(name, description)`` of every built-in scenario, sorted by name."""
    return [
        (name, _parse_builtin(name, entry).description)
        for name, entry in sorted(_builtin_files().items())
    ]


def _parse_builtin(name: str, entry: Traversable) -> Scenario:
    return parse_scenario(entry.read_text(encoding="utf-8"), source=f"{name}.toml")


def read_scenario(ref: str) -> tuple[str, str]:
    """The TOML text of a built-in scenario by name, or of a scenario file by path, and the
    source its messages name (ScenarioError if there is none to read).

    A ref with a path separator or a ``.toml`` suffix, or naming an existing file, is a path;
    otherwise it must be a built-in name.
    """
    builtins = _builtin_files()
    looks_like_path = ref.endswith(".toml") or "/" in ref or "\\" in ref
    if not looks_like_path and ref in builtins:
        return builtins[ref].read_text(encoding="utf-8"), f"{ref}.toml"
    path = Path(ref)
    if not looks_like_path and not path.is_file():
        names = ", ".join(sorted(builtins)) or "none"
        raise ScenarioError(
            f"unknown scenario {ref!r} (built-ins: {names}; or give a path to a .toml file)"
        )
    if not path.exists():
        raise ScenarioError(f"{ref}: no such file")
    if not path.is_file():
        raise ScenarioError(f"{ref}: not a file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{ref}: cannot read: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8"), ref
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{ref}: invalid TOML: not UTF-8 text ({exc.reason})") from None


def load_scenario(ref: str, *, seed: int | None = None) -> Scenario:
    """Load a built-in scenario by name, or a scenario file by path (:func:`read_scenario`;
    ``seed``: see :func:`parse_scenario`)."""
    text, source = read_scenario(ref)
    return parse_scenario(text, source=source, seed=seed)
