"""The Rerun adapter of ``zenfleet monitor``: sinks, the default blueprint, and one method per
kind of batched array from :mod:`zenfleet_operator.monitor_model`.

Entities (the fleet is a few batched entities, one instance per agent, whatever its size):

* ``map`` — a static y-flip so the 2D view shows y up; under it ``map/arena``, ``map/grid``,
  ``map/scale``, ``map/obstacles/discs`` and ``map/obstacles/outlines`` (static), and per world
  tick ``map/agents`` (points in each agent's colour, its id for hovering), ``map/labels``
  (ids beside the agents, in white, while the fleet is small),
  ``map/status`` (rings in the colour of each agent's status, unless driving),
  ``map/headings`` (arrows), ``map/movers``, ``map/trail`` (one segment per agent every few
  ticks, shown over a time range), ``map/rays`` (optional), ``map/goals`` (crosses, when they
  change);
* ``series/<quantity>`` — one scalar per agent per tick (A², B², Δφ_OA, Δφ_DTG, φ_ref, v_ref,
  wheel references, measured speed), each line named by agent id;
* ``events/<agent id>`` and ``events/monitor`` — text logs.

Timelines: ``tick`` (sequence) and ``sim_time`` (seconds, a duration).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from zenfleet_operator.monitor_model import (
    QUANTITIES,
    SPEED,
    Colors,
    FleetIndex,
    Floats,
    MapFrame,
    Rays,
    SeriesRows,
    StaticScene,
    agent_colors,
    goal_crosses,
    grid,
    labels_shown,
)
from zenfleet_operator.monitor_timing import TimingRow
from zenfleet_operator.viewer import (
    DEFAULT_GRPC_PORT,
    DEFAULT_SPAWN_PORT,
    DEFAULT_WEB_PORT,
    client_host,
    grpc_url,
    web_viewer_url,
)

APPLICATION_ID: Final = "zenfleet"
TRAIL_SECONDS: Final = 20.0
SERIES_NAMES: Final = {**QUANTITIES, SPEED: "speed (m/s)"}
#: The world's timing figures (one line each in one plot): entity name -> display name.
TIMING_NAMES: Final = {
    "rtf": "real-time factor",
    "late_share": "late ticks (share)",
    "fresh_share": "fresh commands (share)",
}
_TIMING_COLORS: Final = {
    "rtf": (255, 255, 255, 255),
    "late_share": (255, 90, 90, 255),
    "fresh_share": (80, 200, 120, 255),
}
_OBSTACLE_COLOR: Final = (120, 120, 120, 255)
_ARENA_COLOR: Final = (200, 200, 200, 255)
_MOVER_COLOR: Final = (225, 225, 235, 255)  # light grey: apart from every agent's colour
_LABEL_COLOR: Final = (255, 255, 255, 255)
_LABEL_LIFT_M: Final = 0.22  # a label's anchor above the body's rim
_GRID_COLOR: Final = (60, 62, 72, 255)
_SCALE_COLOR: Final = (170, 170, 180, 255)
_RAY_HIT: Final = (255, 80, 80, 200)
_RAY_FREE: Final = (200, 200, 200, 60)
VIEWER_GRACE_S: Final = 1.5
_DETACHED: list[subprocess.Popen[bytes]] = []


class SinkError(RuntimeError):
    """A sink could not be opened (unwritable file, port in use …); one readable line."""


@dataclass(frozen=True, slots=True)
class SinkOptions:
    """Where the recording goes: any of a file, a served gRPC + web viewer, a native viewer.

    ``bind`` is the address the served gRPC and web viewer listen on (loopback by default);
    ``recording_id`` lets several processes log into one recording.
    """

    save: Path | None = None
    serve: bool = False
    spawn: bool = False
    bind: str = "127.0.0.1"
    grpc_port: int = DEFAULT_GRPC_PORT
    web_port: int = DEFAULT_WEB_PORT
    spawn_port: int = DEFAULT_SPAWN_PORT
    recording_id: str | None = None

    @property
    def any(self) -> bool:
        return self.save is not None or self.serve or self.spawn


def blueprint() -> rrb.Blueprint:
    """The default layout: the map and the event log on the left, the time series on the right."""
    trail_range = [
        rrb.VisibleTimeRange(
            "sim_time",
            start=rrb.TimeRangeBoundary.cursor_relative(seconds=-TRAIL_SECONDS),
            end=rrb.TimeRangeBoundary.cursor_relative(),
        ),
        rrb.VisibleTimeRange(
            "tick",
            start=rrb.TimeRangeBoundary.cursor_relative(seq=-400),
            end=rrb.TimeRangeBoundary.cursor_relative(),
        ),
    ]
    # No legend: it covers the data, and at 20 agents lists a few of them. A line has its
    # agent's colour on the map too, and hovering it names the agent.
    plots = [
        rrb.TimeSeriesView(
            origin=f"/series/{name}", name=title, plot_legend=rrb.PlotLegend(visible=False)
        )
        for name, title in SERIES_NAMES.items()
    ]
    plots.append(
        rrb.TimeSeriesView(
            origin="/world/timing", name="world: real-time factor, late ticks, fresh commands"
        )
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(
                    origin="/",
                    contents="/map/**",
                    name="map (y up, grid and scale in m)",
                    background=(25, 25, 30, 255),
                    overrides={
                        "/map/trail": [
                            rrb.VisibleTimeRanges(trail_range),
                            rr.LineStrips2D.from_fields().visualizer(),
                        ]
                    },
                ),
                rrb.TextLogView(origin="/events", name="events"),
                row_shares=[3, 1],
            ),
            rrb.Grid(*plots, grid_columns=3),
            column_shares=[3, 2],
        ),
        # Simulated seconds, not tick numbers, on the plots' x axes and the time line.
        rrb.TimePanel(timeline="sim_time", state="collapsed"),
        collapse_panels=True,
    )


def _free_port_check(host: str, port: int) -> None:
    with socket.socket() as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError as exc:
            raise SinkError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None


def _wait_port(
    host: str,
    port: int,
    child: subprocess.Popen[bytes],
    timeout_s: float,
    what: str = "the web viewer server",
) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if child.poll() is not None:
            raise SinkError(f"{what} exited with code {child.returncode}")
        try:
            with socket.create_connection((host, port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)  # polling a socket: the viewer server has no other readiness signal
    raise SinkError(f"{what} did not open port {port} within {timeout_s:.0f} s")


def _with_parent_death_signal(argv: list[str]) -> list[str]:
    """``argv`` run so the kernel SIGTERMs it if the monitor dies unclean (util-linux setpriv;
    a preexec_fn would be unsafe in a process that already runs Rerun and Zenoh threads)."""
    setpriv = shutil.which("setpriv")
    return [setpriv, "--pdeathsig", "SIGTERM", "--", *argv] if setpriv else argv


def rerun_executable() -> Path:
    """The ``rerun`` binary shipped in the rerun-sdk wheel."""
    import rerun_cli  # type: ignore[import-untyped]

    return Path(rerun_cli.__file__).parent / "rerun"


@dataclass(frozen=True, slots=True)
class ServedRecording:
    """A recording file served to browsers by the rerun CLI (``rerun --serve-web FILE``)."""

    process: subprocess.Popen[bytes]
    url: str

    def stop(self) -> None:
        _terminate(self.process)


def serve_recording(path: Path, *, bind: str, web_port: int, grpc_port: int) -> ServedRecording:
    """Serve ``path`` with a web viewer on ``bind:web_port`` (its data on ``grpc_port``);
    works without a display. Raises SinkError (file missing, port taken, server gone)."""
    if not path.is_file():
        raise SinkError(f"--view {path}: no such recording file")
    for port in (web_port, grpc_port):
        _free_port_check(bind, port)
    host = client_host(bind)
    process = subprocess.Popen(
        _with_parent_death_signal(
            [
                str(rerun_executable()),
                "--serve-web",
                "--bind",
                bind,
                "--web-viewer-port",
                str(web_port),
                "--port",
                str(grpc_port),
                str(path),
            ]
        ),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=dict(os.environ, RERUN_APP_ONLY="true"),
    )
    try:
        _wait_port(host, web_port, process, timeout_s=20.0)
        _wait_port(host, grpc_port, process, timeout_s=20.0, what="the recording's gRPC server")
    except SinkError:
        _terminate(process)
        raise
    url = web_viewer_url(host, web_port, grpc_url(host, grpc_port, "relay"))
    return ServedRecording(process, url)


def _terminate(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


class Recorder:
    """One Rerun recording stream with its sinks; every ``log_*`` call is non-blocking."""

    def __init__(self, options: SinkOptions) -> None:
        self.options = options
        self.recording_id = options.recording_id or str(uuid.uuid4())
        self.rec = rr.RecordingStream(
            APPLICATION_ID,
            recording_id=self.recording_id,
            # Fewer, larger chunks: a 0.1 s batch is still live, and the file stays small.
            batcher_config=rr.ChunkBatcherConfig(flush_tick=0.1),
        )
        self.rec.set_log_tick_enabled(False)
        self.grpc_url: str | None = None
        self.viewer_url: str | None = None
        self.native_viewer_pid: int | None = None
        self._web: subprocess.Popen[bytes] | None = None
        self._styled_version = -1
        self._timing_styled = False
        self._had_movers = False
        self._closed = False
        sinks: list[rr.FileSink | rr.GrpcServerSink | rr.GrpcSink] = []
        try:
            if options.save is not None:
                options.save.parent.mkdir(parents=True, exist_ok=True)
                if options.save.is_dir():
                    raise SinkError(f"--save {options.save}: is a folder")
                sinks.append(rr.FileSink(options.save))
            if options.serve:
                _free_port_check(options.bind, options.grpc_port)
                _free_port_check(options.bind, options.web_port)
                sinks.append(rr.GrpcServerSink(bind_ip=options.bind, port=options.grpc_port))
                self.grpc_url = grpc_url(client_host(options.bind), options.grpc_port, "proxy")
            if options.spawn:
                self._spawn_native_viewer()
                sinks.append(rr.GrpcSink(grpc_url("127.0.0.1", options.spawn_port, "proxy")))
            if sinks:
                self.rec.set_sinks(*sinks, default_blueprint=blueprint())
            else:
                self.rec.send_blueprint(blueprint())
            if options.serve:
                self._start_web_viewer()
        except (OSError, ValueError, RuntimeError) as exc:
            self.close()
            if isinstance(exc, SinkError):
                raise
            raise SinkError(
                str(exc).strip().splitlines()[0] if str(exc).strip() else repr(exc)
            ) from None

    def _spawn_native_viewer(self) -> None:
        """Start the native viewer (the wheel's own binary, whatever PATH says), listening on
        ``spawn_port``; it outlives the monitor, like ``rr.spawn``, so the user can keep looking,
        and a later ``--spawn`` streams into the viewer already on that port."""
        port = self.options.spawn_port
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 0.5):
            return  # a viewer is already listening there (an earlier --spawn): stream into it
        if sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        ):
            raise SinkError(
                "the native viewer cannot start: no DISPLAY "
                "(use --save or --serve on a machine without a screen)"
            )
        # Its stderr goes to an unlinked file: readable if it fails to start, never a full pipe.
        with tempfile.TemporaryFile() as err:
            viewer = subprocess.Popen(
                [str(rerun_executable()), "--port", str(port), "--expect-data-soon"],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=err,
                env=dict(os.environ, RERUN_APP_ONLY="true"),
                start_new_session=True,
            )
            try:
                _wait_port("127.0.0.1", port, viewer, timeout_s=30.0, what="the native viewer")
                # Its gRPC port opens before its window: a missing GPU feature ends it just after.
                try:
                    viewer.wait(timeout=VIEWER_GRACE_S)
                    raise SinkError(f"the native viewer exited with code {viewer.returncode}")
                except subprocess.TimeoutExpired:
                    pass
            except SinkError:
                if viewer.poll() is None:
                    viewer.kill()
                viewer.wait()
                err.seek(0)
                lines = err.read().decode(errors="replace").strip().splitlines()
                detail = f": {lines[-1][:160]}" if lines else ""
                raise SinkError(f"the native viewer did not start{detail}") from None
        _DETACHED.append(viewer)  # it outlives us; never reaped (or warned about) by GC
        self.native_viewer_pid = viewer.pid

    def _start_web_viewer(self) -> None:
        # The SDK's own web server binds every interface; the rerun CLI honours --bind.
        assert self.grpc_url is not None
        opts = self.options
        env = dict(os.environ, RERUN_APP_ONLY="true")
        self._web = subprocess.Popen(
            _with_parent_death_signal(
                [
                    str(rerun_executable()),
                    "--serve-web",
                    "--bind",
                    opts.bind,
                    "--web-viewer-port",
                    str(opts.web_port),
                    self.grpc_url,
                ]
            ),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
        )
        host = client_host(opts.bind)
        _wait_port(host, opts.web_port, self._web, timeout_s=20.0)
        self.viewer_url = web_viewer_url(host, opts.web_port, self.grpc_url)

    # -- time ----------------------------------------------------------------------------------

    def _at(self, tick: int, t_s: float) -> None:
        self.rec.set_time("tick", sequence=tick)
        self.rec.set_time("sim_time", duration=t_s)

    # -- static --------------------------------------------------------------------------------

    def log_scene(self, scene: StaticScene) -> None:
        """The arena and the obstacles, as static data (logged again when the world changes)."""
        rec = self.rec
        rec.log("map", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        rec.log(
            "map/arena",
            rr.LineStrips2D([scene.arena], colors=[_ARENA_COLOR], radii=0.02),
            static=True,
        )
        lines = grid(scene.size_m)
        rec.log(
            "map/grid",
            rr.LineStrips2D(
                lines.lines.astype(np.float32), colors=[_GRID_COLOR], radii=0.008, draw_order=-10.0
            ),
            static=True,
        )
        rec.log(
            "map/scale",
            rr.Points2D(
                lines.mark_positions,
                radii=0.01,
                colors=[_SCALE_COLOR],
                labels=list(lines.mark_labels),
                show_labels=True,
            ),
            static=True,
        )
        rec.log(
            "map/obstacles/discs",
            rr.Points2D(scene.disc_centers, radii=scene.disc_radii, colors=[_OBSTACLE_COLOR]),
            static=True,
        )
        rec.log(
            "map/obstacles/outlines",
            rr.LineStrips2D(list(scene.outlines), colors=[_OBSTACLE_COLOR], radii=0.03),
            static=True,
        )

    def log_series_styles(self, index: FleetIndex) -> None:
        """Name and colour every agent's line in every plot (again when agents are added)."""
        if index.version == self._styled_version:
            return
        self._styled_version = index.version
        names = list(index.ids)
        colors = agent_colors(len(names))
        for name in SERIES_NAMES:
            self.rec.log(
                f"series/{name}",
                rr.SeriesLines(names=names, colors=colors, widths=1.5),
                static=True,
            )

    # -- per tick ------------------------------------------------------------------------------

    def log_frame(self, frame: MapFrame, ids: tuple[str, ...]) -> None:
        """The fleet at one world tick, plus the measured speed of each agent."""
        self._at(frame.tick, frame.t_s)
        rec = self.rec
        shown = ~np.isnan(frame.positions[:, 0])
        labels = [agent_id for agent_id, ok in zip(ids, shown, strict=True) if ok]
        positions = frame.positions[shown]
        colors = frame.colors[shown]
        rec.log(
            "map/agents",
            # The ids are here for hovering; the viewer would draw them in the dot's colour
            # on grey, hard to read, so map/labels draws them in white beside the dot.
            rr.Points2D(
                positions, radii=frame.radii[shown], colors=colors, labels=labels, show_labels=False
            ),
        )
        few = labels_shown(len(ids))
        rec.log(
            "map/labels",
            rr.Points2D(
                (positions + frame.radii[shown, None] * [0.0, 1.0] + [0.0, _LABEL_LIFT_M])[
                    : len(positions) if few else 0
                ],
                radii=0.001,
                colors=[_LABEL_COLOR],
                labels=labels if few else [],
                show_labels=True,
            ),
        )
        rec.log(
            "map/status",
            rr.LineStrips2D(list(frame.rings.strips), colors=frame.rings.colors, radii=0.025),
        )
        rec.log(
            "map/headings",
            rr.Arrows2D(
                origins=positions, vectors=frame.headings[shown], colors=colors, radii=0.02
            ),
        )
        if len(frame.movers) or self._had_movers:
            # An empty batch clears movers that went away.
            self._had_movers = len(frame.movers) > 0
            rec.log(
                "map/movers",
                rr.Points2D(frame.movers[:, :2], radii=frame.movers[:, 2], colors=[_MOVER_COLOR]),
            )
        rec.log(f"series/{SPEED}", rr.Scalars(frame.speeds))

    def log_trail(self, tick: int, t_s: float, segments: Floats) -> None:
        self._at(tick, t_s)
        keep = ~np.isnan(segments[:, 0, 0])
        colors = agent_colors(len(segments))[keep]
        self.rec.log(
            "map/trail",
            rr.LineStrips2D(segments[keep].astype(np.float32), colors=colors, radii=0.015),
        )

    def log_rays(self, tick: int, t_s: float, rays: Rays) -> None:
        self._at(tick, t_s)
        colors = np.where(rays.hits[:, None], np.array(_RAY_HIT), np.array(_RAY_FREE)).astype(
            np.uint8
        )
        self.rec.log(
            "map/rays",
            rr.LineStrips2D(rays.segments.astype(np.float32), colors=colors, radii=0.005),
        )

    def log_goals(
        self, tick: int, t_s: float, ids: tuple[str, ...], goals: Floats, colors: Colors
    ) -> None:
        """Each goal as a cross in its agent's colour (two segments per goal)."""
        self._at(tick, t_s)
        self.rec.log(
            "map/goals",
            rr.LineStrips2D(
                goal_crosses(goals).astype(np.float32),
                colors=np.repeat(colors, 2, axis=0),
                radii=0.025,
                labels=[f"goal {a}" for a in ids for _ in range(2)],
                show_labels=False,
            ),
        )

    def log_series(self, rows: SeriesRows) -> None:
        """Controller internals, one row per tick (one scalar per agent in each plot)."""
        for r in range(len(rows)):
            self._at(int(rows.ticks[r]), float(rows.t_s[r]))
            for name, values in rows.values.items():
                self.rec.log(f"series/{name}", rr.Scalars(values[r]))

    def log_timing(self, tick: int, t_s: float, row: TimingRow) -> None:
        """The world's timing figures at one tick (see :mod:`zenfleet_operator.monitor_timing`)."""
        self._at(tick, t_s)
        if not self._timing_styled:
            self._timing_styled = True
            for name, title in TIMING_NAMES.items():
                self.rec.log(
                    f"world/timing/{name}",
                    rr.SeriesLines(names=title, colors=_TIMING_COLORS[name], widths=1.5),
                    static=True,
                )
        for name in TIMING_NAMES:
            self.rec.log(f"world/timing/{name}", rr.Scalars(getattr(row, name)))

    def log_event(self, tick: int, t_s: float, source: str, text: str, level: str) -> None:
        self._at(tick, t_s)
        self.rec.log(f"events/{source}", rr.TextLog(text, level=level))

    # -- end -----------------------------------------------------------------------------------

    def close(self) -> None:
        """Flush and close every sink (the .rrd gets its footer), stop the web viewer server."""
        if self._closed:
            return
        self._closed = True
        try:
            with contextlib.suppress(Exception):
                self.rec.flush(timeout_sec=10.0)
            with contextlib.suppress(Exception):
                self.rec.disconnect()
        finally:
            if self._web is not None:
                _terminate(self._web)
