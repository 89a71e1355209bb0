"""``zenfleet monitor``: stream the fleet into Rerun — a file, a served web viewer, a native one.

A separate process: the world and the agents never import rerun and never wait on it.
SIGINT/SIGTERM close the recording cleanly, so a saved .rrd is complete.
"""

from __future__ import annotations

import argparse
import logging
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

import zenoh

from zenfleet_operator.monitor import Recorder, SinkError, SinkOptions, serve_recording
from zenfleet_operator.monitor_service import MonitorOptions, MonitorStats, run_monitor
from zenfleet_operator.viewer import (
    DEFAULT_GRPC_PORT,
    DEFAULT_SPAWN_PORT,
    DEFAULT_WEB_PORT,
    port_number,
)
from zenfleet_protocol import keys
from zenfleet_protocol.bus import (
    BusConfigError,
    BusOptions,
    add_bus_arguments,
    make_config,
    serve,
)
from zenfleet_protocol.process import (
    EXIT_OK,
    OneLineParser,
    RuntimeFailure,
    StopFlag,
    UsageError,
    examples,
    positive,
    run_cli,
    stop_on_signals,
)

PROG = "zenfleet monitor"


def _recording_id(text: str) -> str:
    if not 1 <= len(text) <= 128 or not all(c.isalnum() or c in "-_." for c in text):
        raise argparse.ArgumentTypeError(
            f"expected 1 to 128 of A-Z a-z 0-9 - _ ., got {text[:40]!r}"
        )
    return text


def summary(stats: MonitorStats) -> str:
    """One line of counters: what was logged and what was rejected."""
    return (
        f"logged {stats.logged['world_state']} world ticks, "
        f"{stats.logged['series_row']} controller rows, {stats.logged['event']} events; "
        f"rejected {sum(stats.rejected.values())}"
    )


def _name(text: str) -> str:
    try:
        return keys.validate_agent_id(text)
    except keys.InvalidIdError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=PROG,
        description="Stream the fleet (world, agents, events) into Rerun. "
        "Sinks can be combined; at least one is needed. Or, with --view, show a recording.",
        epilog=examples(
            "zenfleet monitor --save run.rrd                 a recording file",
            "zenfleet monitor --serve --web-port 9190 --grpc-port 9976",
            "zenfleet monitor --view out/up-default-20260101-120000/fleet.rrd",
        ),
    )
    parser.add_argument("--save", type=Path, metavar="FILE.rrd", help="write a recording file")
    parser.add_argument(
        "--serve", action="store_true", help="serve gRPC and a web viewer; prints the viewer URL"
    )
    parser.add_argument("--spawn", action="store_true", help="start the native Rerun viewer")
    parser.add_argument(
        "--bind",
        default="127.0.0.1",
        metavar="ADDR",
        help="address --serve listens on (default 127.0.0.1: this machine only)",
    )
    parser.add_argument(
        "--grpc-port",
        type=port_number,
        default=DEFAULT_GRPC_PORT,
        metavar="PORT",
        help=f"with --serve or --view: the gRPC server's port (default {DEFAULT_GRPC_PORT})",
    )
    parser.add_argument(
        "--web-port",
        type=port_number,
        default=DEFAULT_WEB_PORT,
        metavar="PORT",
        help=f"with --serve or --view: the web viewer's port (default {DEFAULT_WEB_PORT})",
    )
    parser.add_argument(
        "--spawn-port",
        type=port_number,
        default=DEFAULT_SPAWN_PORT,
        metavar="PORT",
        help=f"port of the native viewer (default {DEFAULT_SPAWN_PORT})",
    )
    parser.add_argument(
        "--view",
        type=Path,
        metavar="FILE.rrd",
        help="serve a web viewer of a recording file (no display needed; no bus) until Ctrl-C",
    )
    parser.add_argument(
        "--recording-id",
        type=_recording_id,
        metavar="ID",
        help="log into this recording (share it to merge several processes into one)",
    )
    parser.add_argument(
        "--name",
        type=_name,
        default="monitor",
        help="liveliness name: zenfleet/alive/monitor/NAME while following (default monitor)",
    )
    parser.add_argument("--rays", action="store_true", help="also draw every sensor ray")
    parser.add_argument(
        "--stats", type=Path, metavar="FILE.json", help="write counters and latencies on exit"
    )
    parser.add_argument(
        "--status-every",
        type=positive(float),
        metavar="S",
        help="print a one-line progress report every S seconds",
    )
    parser.add_argument(
        "--log-level", default="WARNING", choices=("DEBUG", "INFO", "WARNING", "ERROR")
    )
    add_bus_arguments(parser)
    return parser


def _view(args: argparse.Namespace) -> int:
    """``--view FILE.rrd``: serve the file to browsers until SIGINT/SIGTERM."""
    if args.save is not None or args.serve or args.spawn:
        raise UsageError("--view shows a recording: it takes no --save, --serve or --spawn")
    if args.grpc_port == args.web_port:
        raise UsageError("--grpc-port and --web-port must differ")
    if not args.view.is_file():
        raise UsageError(f"--view {args.view}: no such recording file")
    try:
        served = serve_recording(
            args.view, bind=args.bind, web_port=args.web_port, grpc_port=args.grpc_port
        )
    except SinkError as exc:
        raise RuntimeFailure(str(exc)) from None
    try:
        with stop_on_signals(StopFlag()) as stop:
            print(f"{PROG}: web viewer of {args.view} at {served.url}", flush=True)
            print(f"{PROG}: open it in a browser; Ctrl-C to stop", flush=True)
            while not stop.wait(0.5):
                if served.process.poll() is not None:
                    raise RuntimeFailure(
                        f"the web viewer server exited with code {served.process.returncode}"
                    )
            print(f"{PROG}: {stop.reason}; stopped", flush=True)
    finally:
        served.stop()
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    def body() -> int:
        if args.view is not None:
            return _view(args)
        logging.basicConfig(level=args.log_level, format=f"{PROG}: %(message)s")
        if args.save is not None and args.save.suffix != ".rrd":
            raise UsageError(f"--save {args.save}: the file name must end in .rrd")
        sinks = SinkOptions(
            save=args.save,
            serve=args.serve,
            spawn=args.spawn,
            bind=args.bind,
            grpc_port=args.grpc_port,
            web_port=args.web_port,
            spawn_port=args.spawn_port,
            recording_id=args.recording_id,
        )
        if not sinks.any:
            raise UsageError("no sink: give --save FILE.rrd, --serve and/or --spawn")
        if args.serve and args.grpc_port == args.web_port:
            raise UsageError("--grpc-port and --web-port must differ")
        options = BusOptions.from_args(args)
        try:
            make_config(options)  # a bad endpoint or config file is reported before any sink
        except BusConfigError as exc:
            raise UsageError(str(exc)) from None
        try:
            recorder = Recorder(sinks)
        except SinkError as exc:
            raise RuntimeFailure(str(exc)) from None

        def follow(session: zenoh.Session, stop: StopFlag) -> None:
            if args.save is not None:
                viewer = shutil.which("rerun", path=str(Path(sys.executable).parent)) or "rerun"
                print(f"{PROG}: recording to {args.save}; open it with: {viewer} {args.save}")
            if args.spawn and recorder.native_viewer_pid is None:
                print(f"{PROG}: streaming into the native viewer already on port {args.spawn_port}")
            elif args.spawn:
                print(
                    f"{PROG}: native viewer started (pid {recorder.native_viewer_pid}), "
                    f"listening on port {args.spawn_port}"
                )
            if recorder.viewer_url is not None:
                print(f"{PROG}: web viewer at {recorder.viewer_url}")
                print(f"{PROG}: gRPC at {recorder.grpc_url}")
            print(f"{PROG}: recording id {recorder.recording_id}", flush=True)
            stats = run_monitor(
                session,
                recorder,
                stop,
                MonitorOptions(
                    rays=args.rays,
                    stats=args.stats,
                    status_every_s=args.status_every,
                    name=args.name,
                ),
                on_ready=lambda: print(f"{PROG}: following the fleet", flush=True),
                on_status=lambda stats: print(f"{PROG}: {summary(stats)}", flush=True),
            )
            recorder.close()  # before the line below: the file is complete once it is printed
            print(f"{PROG}: {stop.reason or 'stopped'}; {summary(stats)}", flush=True)

        try:
            serve(options, follow)
        finally:
            recorder.close()
        return EXIT_OK

    return run_cli(PROG, body)


if __name__ == "__main__":
    sys.exit(main())
