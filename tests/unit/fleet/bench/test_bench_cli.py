"""``zenfleet bench``: JSON of docs/design.md §6, plots, and one-line errors for bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from zenfleet.bench.cli import main
from zenfleet.bench.suites import scenario_case, suite_names
from zenfleet.cli import VERBS
from zenfleet_agent.controllers.registry import controller_names
from zenfleet_world.scenario import builtin_scenarios, load_scenario


def run(argv: list[str]) -> int:
    """``main`` as the zenfleet command runs it (argparse's usage errors exit)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 2


def test_bench_is_a_registered_verb() -> None:
    assert "bench" in VERBS


def test_json_and_plots(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bench.json"
    plots = tmp_path / "plots"
    code = main(
        [
            "--suite", "goalnear", "--seeds", "2",
            "--controller", "paper", "--controller", "straight",
            "--json", str(out), "--plots", str(plots), "--quiet",
        ]
    )  # fmt: skip
    assert code == 0
    doc = json.loads(out.read_text())
    assert [(r["scenario"], r["seed"], r["controller"]) for r in doc["runs"]] == [
        ("goalnear", 0, "paper"),
        ("goalnear", 1, "paper"),
        ("goalnear", 0, "straight"),
        ("goalnear", 1, "straight"),
    ]
    for run in doc["runs"]:
        assert run["mode"] == "in-process" and run["ticks"] > 0
        (agent,) = run["agents"]
        for key in (
            "id",
            "success",
            "contacts",
            "time_s",
            "path_m",
            "straight_m",
            "min_clearance_m",
        ):
            assert key in agent
        for key in ("shortest_ratio", "oscillation_per_m", "chatter_per_m"):
            assert key in agent
        assert (agent["time_s"] is None) == (not agent["success"])
    paper = [r["agents"][0] for r in doc["runs"] if r["controller"] == "paper"]
    assert all(a["success"] for a in paper)
    figures = {
        "goalnear-paper.png",
        "goalnear-straight.png",
        "goalnear-overlay.png",  # two controllers on one scene
        "summary.png",
    }
    assert {p.name for p in plots.iterdir()} == figures
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in plots.iterdir())
    printed = capsys.readouterr().out
    assert "goalnear" in printed and "success" in printed
    # It says where it wrote, every file.
    assert f"zenfleet bench: 4 figures in {plots}/:" in printed
    assert {Path(line.strip()).name for line in printed.splitlines() if line.startswith("  /")} == (
        figures
    )


@pytest.mark.parametrize(("fmt", "magic"), [("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_figures_in_a_vector_format(tmp_path: Path, fmt: str, magic: bytes) -> None:
    plots = tmp_path / "plots"
    args = ["--suite", "goalnear", "--plots", str(plots), "--plot-format", fmt, "--quiet"]
    assert main(args) == 0
    names = {p.name for p in plots.iterdir()}
    assert names == {f"goalnear-paper.{fmt}", f"summary.{fmt}"}  # one controller: no overlay
    assert all(p.read_bytes()[: len(magic)] == magic for p in plots.iterdir())


SEEDED = """
name = "seeded"
seed = 42
[world]
size = [6.0, 6.0]
duration = 1.0
[[groups]]
pattern = "random"
count = 3
prefix = "r"
"""


def test_a_scenario_file_is_run_from_its_own_seed(tmp_path: Path) -> None:
    # The file's seed first (what `up` and `world` run), then the next ones; each seed draws
    # the random group anew (and the sensor noise), as the file's own seed does.
    path = tmp_path / "seeded.toml"
    path.write_text(SEEDED)
    out = tmp_path / "bench.json"
    assert main(["--scenario", str(path), "--seeds", "2", "--json", str(out), "--quiet"]) == 0
    assert [r["seed"] for r in json.loads(out.read_text())["runs"]] == [42, 43]
    case = scenario_case(str(path))
    assert case.first_seed == 42
    expected = load_scenario(str(path)), load_scenario(str(path), seed=43)
    path.unlink()  # the case read the file once
    first, second = case.make(42), case.make(43)
    assert (first, second) == expected and second.seed == 43
    assert [a.start for a in first.agents] != [a.start for a in second.agents]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--suite", "nope"], "unknown suite 'nope'"),
        (["--controller", "nope"], "unknown controller 'nope'"),
        (["--scenario", "missing.toml"], "missing.toml: no such file"),
        (["--seeds", "0"], "--seeds"),
        (["--frobnicate"], "unrecognized arguments"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) >= 1 and message in err[-1], err


@settings(max_examples=40, deadline=None)
@given(
    option=st.sampled_from(["--suite", "--controller", "--scenario", "--seeds"]),
    value=st.text(min_size=1, max_size=20).filter(lambda v: not v.startswith("-")),
)
def test_any_bad_value_is_a_usage_error_not_a_crash(option: str, value: str) -> None:
    valid = {
        "--suite": set(suite_names()),
        "--controller": set(controller_names()),
        "--scenario": {name for name, _ in builtin_scenarios()},
        "--seeds": set(),
    }[option]
    assume(value not in valid and not (option == "--seeds" and value.strip().isdigit()))
    assert run([option, value, "--quiet"]) == 2
