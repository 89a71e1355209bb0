"""The layout of docs/design.md §1: source roots hold uniquely named packages, never a root package.

A top-level ``operator/__init__.py`` would shadow the standard library's ``operator`` module
(from the repo root even ``import numpy`` then fails), so this test fails if any root folder
becomes a package.
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SOURCE_ROOTS = {
    "protocol": "zenfleet_protocol",
    "world": "zenfleet_world",
    "agent": "zenfleet_agent",
    "operator": "zenfleet_operator",
    "fleet": "zenfleet",
}


@pytest.mark.parametrize("folder", sorted(p.name for p in REPO.iterdir() if p.is_dir()))
def test_no_root_folder_is_a_package(folder: str) -> None:
    assert not (REPO / folder / "__init__.py").exists(), (
        f"{folder}/__init__.py makes a top-level package {folder!r}"
        + (" that shadows the standard library" if folder in sys.stdlib_module_names else "")
    )


@pytest.mark.parametrize(("root", "package"), sorted(SOURCE_ROOTS.items()))
def test_each_source_root_holds_its_package(root: str, package: str) -> None:
    assert (REPO / root / package / "__init__.py").is_file()
    assert package not in sys.stdlib_module_names


def test_hatchling_ships_exactly_the_source_packages() -> None:
    config = tomllib.loads((REPO / "pyproject.toml").read_text())
    packages = config["tool"]["hatch"]["build"]["targets"]["wheel"]["packages"]
    assert sorted(packages) == sorted(f"{root}/{pkg}" for root, pkg in SOURCE_ROOTS.items())
    assert config["build-system"]["build-backend"] == "hatchling.build"


@pytest.mark.parametrize("folder", ["tests", "deploy", "docs", "scenarios"])
def test_the_other_top_level_folders_exist(folder: str) -> None:
    assert (REPO / folder).is_dir()


def test_importing_operator_still_gives_the_standard_library() -> None:
    import operator

    assert hasattr(operator, "itemgetter")
