"""``zenfleet bench``: run suites and scenario files in-process, write JSON, draw figures.

    zenfleet bench [--suite NAME]… [--scenario FILE]… [--controller NAME]… [--seeds N]
                   [--distributed] [--json FILE] [--plots DIR]

Every (case, seed, controller) is one :func:`~zenfleet.bench.runner.run_in_process` run; the
JSON (docs/design.md §6) is ``{runs: [{scenario, seed, controller, mode, ticks, agents: [...]}]}``
with the metrics of :mod:`zenfleet.bench.metrics` per agent, plus a ``summary`` list (one
entry per case and controller, robots only — movers are the scenery). ``--plots DIR`` draws
the first seed of every case and controller, and a summary table.
"""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from zenfleet.bench.metrics import AgentMetrics, agent_metrics, run_record
from zenfleet.bench.runner import run_in_process
from zenfleet.bench.suites import Case, scenario_case, suite, suite_names
from zenfleet_agent.controllers.registry import controller_names
from zenfleet_protocol.bus import BusOptions, add_bus_arguments
from zenfleet_protocol.process import (
    EXIT_OK,
    OneLineParser,
    UsageError,
    examples,
    positive,
    run_cli,
    warn,
)
from zenfleet_world.scenario import ScenarioError

PROG = "zenfleet bench"
PLOT_FORMATS = ("png", "svg", "pdf")  # matplotlib's writers of zenfleet.bench.figures
SUMMARY_COLUMNS = (
    "case",
    "controller",
    "robots",
    "success",
    "contact_runs",
    "min_clearance_m",
    "median_clearance_m",
    "median_time_s",
    "median_shortest_ratio",
    "oscillation_per_m",
    "chatter_per_m",
    "blocked",
)


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog=PROG,
        description="Run bench suites in-process and measure.",
        epilog="The Zenoh bus flags set the bus of --distributed's processes (with --connect, "
        "that router instead of one of their own); the in-process bench opens no session.\n\n"
        + examples(
            "zenfleet bench --scenario default --seeds 10",
            "zenfleet bench --suite quick --controller paper --controller apf --plots out/figs",
            "zenfleet bench --scenario paper-moving --plots out/figs --plot-format svg",
        ),
    )
    parser.add_argument(
        "--suite",
        action="append",
        default=[],
        metavar="NAME",
        help=f"a suite ({', '.join(suite_names())}); repeatable",
    )
    parser.add_argument(
        "--scenario",
        action="append",
        default=[],
        metavar="FILE",
        help="a scenario file or built-in name; repeatable",
    )
    parser.add_argument(
        "--controller",
        action="append",
        default=[],
        metavar="NAME",
        help=f"controller ({', '.join(controller_names())}); repeatable (default paper)",
    )
    parser.add_argument(
        "--seeds",
        type=positive(int),
        default=1,
        metavar="N",
        help="N seeds from the first: a scenario file's own seed, 0 for a family (default 1)",
    )
    parser.add_argument("--json", type=Path, metavar="FILE", help="write the results as JSON")
    parser.add_argument(
        "--plots",
        type=Path,
        metavar="DIR",
        help="draw figures into DIR: each case's first seed per controller, the controllers "
        "overlaid, and a summary chart with 95%% intervals over the seeds",
    )
    parser.add_argument(
        "--plot-format",
        choices=PLOT_FORMATS,
        default="png",
        help="file format of the figures (default png; svg and pdf are vector)",
    )
    parser.add_argument("--quiet", action="store_true", help="print only the summary")
    parser.add_argument(
        "--distributed",
        action="store_true",
        help="run each case over real processes (router, world --lockstep, one per agent); "
        "reproduces the in-process run bit for bit",
    )
    add_bus_arguments(parser)  # docs/design.md §6: every process takes them (the epilog says how)
    return parser


def summarize(label: str, controller: str, metrics: list[AgentMetrics]) -> dict[str, Any]:
    """One summary row over the robots (not the movers) of every run of a case."""
    robots = [m for m in metrics if m.role == "robot" and m.straight_m is not None]
    ok = [m for m in robots if m.success]

    def median(values: list[float]) -> float | None:
        return statistics.median(values) if values else None

    return {
        "case": label,
        "controller": controller,
        "robots": len(robots),
        "success": len(ok) / len(robots) if robots else None,
        "contact_runs": sum(1 for m in robots if m.contacts > 0),
        "min_clearance_m": min((m.min_clearance_m for m in robots), default=None),
        "median_clearance_m": median([m.min_clearance_m for m in robots]),
        "median_time_s": median([m.time_s for m in ok if m.time_s is not None]),
        "median_shortest_ratio": median(
            [m.shortest_ratio for m in ok if m.shortest_ratio is not None]
        ),
        "oscillation_per_m": statistics.fmean([m.oscillation_per_m for m in robots])
        if robots
        else None,
        "chatter_per_m": statistics.fmean([m.chatter_per_m for m in robots]) if robots else None,
        "blocked": sum(1 for m in robots if m.final_status == "blocked"),
    }


def _cases(args: Any) -> list[Case]:
    cases: list[Case] = []
    for name in args.suite:
        try:
            cases += suite(name)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        except ScenarioError as exc:
            raise UsageError(str(exc)) from None
    for ref in args.scenario:
        try:
            cases.append(scenario_case(ref))
        except ScenarioError as exc:
            raise UsageError(str(exc)) from None
    return cases or suite("quick")


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    def body() -> int:
        known = controller_names()
        controllers = args.controller or ["paper"]
        for name in controllers:
            if name not in known:
                raise UsageError(f"unknown controller {name!r} (choose from {', '.join(known)})")
        cases = _cases(args)
        bus = BusOptions.from_args(args)
        if args.plots is not None:
            try:
                args.plots.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise UsageError(f"--plots {args.plots}: {exc.strerror or exc}") from None
        runs: list[dict[str, Any]] = []
        summary: list[dict[str, Any]] = []
        warned: set[str] = set()
        figures = None
        if args.plots is not None:
            from zenfleet.bench.figures import Figures

            figures = Figures(args.plots, args.plot_format)
        for case in cases:
            for controller in controllers:
                collected: list[AgentMetrics] = []
                for seed in range(case.first_seed, case.first_seed + args.seeds):
                    try:
                        scenario = case.make(seed)
                    except ScenarioError as exc:
                        raise UsageError(str(exc)) from None
                    for warning in scenario.warnings:  # each once: seeds can differ
                        if warning not in warned:
                            warned.add(warning)
                            warn(PROG, warning)
                    started = time.perf_counter()
                    if args.distributed:
                        from zenfleet.bench.distributed import run_distributed

                        result = run_distributed(
                            scenario, controller=controller, seed=seed, bus=bus
                        )
                    else:
                        result = run_in_process(scenario, controller=controller, seed=seed)
                    metrics = agent_metrics(result)
                    collected += metrics
                    runs.append(run_record(result, metrics, scenario_name=case.label))
                    if not args.quiet:
                        robots = [m for m in metrics if m.role == "robot"]
                        ok = sum(m.success for m in robots)
                        print(
                            f"{case.label} seed {seed} {controller}: {ok}/{len(robots)} robots "
                            f"succeeded, {result.ticks} ticks "
                            f"({time.perf_counter() - started:.1f} s)",
                            flush=True,
                        )
                    if figures is not None:
                        figures.add(case.label, controller, result, metrics)
                summary.append(summarize(case.label, controller, collected))
        _print_summary(summary)
        if args.json is not None:
            try:
                args.json.write_text(json.dumps({"runs": runs, "summary": summary}, indent=1))
            except OSError as exc:
                raise UsageError(f"--json {args.json}: {exc.strerror or exc}") from None
        if figures is not None:
            try:
                written = figures.write()
            except OSError as exc:
                raise UsageError(f"--plots {args.plots}: {exc.strerror or exc}") from None
            print(f"{PROG}: {len(written)} figures in {args.plots}/:", flush=True)
            for path in written:
                print(f"  {path}", flush=True)
        return EXIT_OK

    return run_cli(PROG, body)


def _print_summary(rows: list[dict[str, Any]]) -> None:
    def cell(value: Any) -> str:
        if value is None:
            return "-"
        if isinstance(value, float):
            return f"{value:.3g}"
        return str(value)

    table = [list(SUMMARY_COLUMNS), *[[cell(r[c]) for c in SUMMARY_COLUMNS] for r in rows]]
    widths = [max(len(row[i]) for row in table) for i in range(len(SUMMARY_COLUMNS))]
    for row in table:
        print("  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)))
