"""Named suites of bench cases: a case is a label and a ``seed -> Scenario`` factory.

Suites: ``paper`` (the paper's two experiments, scenarios/paper-*.toml), one suite per family
of :mod:`zenfleet.bench.families` (``gap``, ``corridor``, …), ``families`` (all of them),
``quick`` (the paper scenarios and one case of a few families, for a fast look), ``all``.
A case's seeds start at ``first_seed``: a scenario file's own ``seed`` (so a bench of a file
runs first what ``up`` and ``world`` run), 0 for a family. A file's case loads the file anew for
each seed, which replaces the file's for every draw (random groups' placements, sensor noise);
a family's seed generates its scene.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from zenfleet.bench.families import FAMILIES
from zenfleet_world.info import wire_checked
from zenfleet_world.scenario import Scenario, parse_scenario, read_scenario

PAPER_SCENARIOS = ("paper-stationary", "paper-moving")
QUICK_FAMILIES = ("gap", "corridor", "wall", "goalnear", "clutter", "crossing", "swap")


@dataclass(frozen=True)
class Case:
    """One bench case: ``make(seed)`` builds its scenario for that seed; ``--seeds N`` runs
    ``first_seed`` .. ``first_seed + N - 1``."""

    label: str
    make: Callable[[int], Scenario]
    first_seed: int = 0


def scenario_case(ref: str) -> Case:
    """A case from a built-in scenario name or a scenario file (ScenarioError if bad). The
    file is read once; another seed parses its text again (its random groups are drawn at
    parse time). The wire check is the base's: a seed moves bodies, not the info's size."""
    text, source = read_scenario(ref)
    base = wire_checked(parse_scenario(text, source=source))

    def make(seed: int) -> Scenario:
        return base if seed == base.seed else parse_scenario(text, source=source, seed=seed)

    return Case(base.name, make, base.seed)


def family_case(name: str) -> Case:
    return Case(name, FAMILIES[name])


def suite_names() -> tuple[str, ...]:
    return ("paper", "quick", "families", "all", *FAMILIES)


def suite(name: str) -> list[Case]:
    """The cases of suite ``name``; ValueError names the choices."""
    if name == "paper":
        return [scenario_case(ref) for ref in PAPER_SCENARIOS]
    if name == "quick":
        return suite("paper") + [family_case(f) for f in QUICK_FAMILIES]
    if name == "families":
        return [family_case(f) for f in FAMILIES]
    if name == "all":
        return suite("paper") + suite("families")
    if name in FAMILIES:
        return [family_case(name)]
    raise ValueError(f"unknown suite {name!r} (choose from {', '.join(suite_names())})")
