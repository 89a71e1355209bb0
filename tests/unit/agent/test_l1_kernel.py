"""The compiled L1 kernel (agent/zenfleet_agent/paper_layers/_l1_kernel.c) against its
pure-Python references in l1_avoidance.py: bit-identical results (floats equal *and* of the
same sign, NaN where NaN, the same exception where the reference raises) on random inputs
including ±0.0, points on the robot's centre, huge and tiny values, infinities and NaNs.

The kernel under test is the one the package imports; when it is not built (a machine without
a compiler at install time) the tests compile it from source into a temporary directory, so
the equivalence tests always run. In CI (``CI=true``) the package's own kernel must be built.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import itertools
import math
import os
from collections.abc import Callable
from functools import partial
from pathlib import Path
from types import ModuleType
from typing import Any
from unittest import mock

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from zenfleet_agent.controller import Observation, Platform
from zenfleet_agent.paper import PaperController, static_params
from zenfleet_agent.paper_layers import arbitration, compiled, openings
from zenfleet_agent.paper_layers import l0_motion as l0
from zenfleet_agent.paper_layers import l1_avoidance as l1
from zenfleet_agent.paper_layers import l2_goal as l2
from zenfleet_agent.paper_layers.prediction import PredictionParams
from zenfleet_protocol.messages import Enables

ROOT = Path(__file__).resolve().parents[3]
SOURCE = ROOT / "agent" / "zenfleet_agent" / "paper_layers" / "_l1_kernel.c"


def compiled_from_source(directory: Path) -> ModuleType:
    """The kernel compiled by hatch_build.py's own function into ``directory``."""
    spec = importlib.util.spec_from_file_location("zenfleet_hatch_build", ROOT / "hatch_build.py")
    assert spec is not None and spec.loader is not None
    hook = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hook)
    built = hook.compile_kernel(directory)
    spec = importlib.util.spec_from_file_location("zenfleet_agent.paper_layers._l1_kernel", built)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def kernel(tmp_path_factory: pytest.TempPathFactory) -> ModuleType:
    if compiled.KERNEL is not None:
        return compiled.KERNEL
    return compiled_from_source(tmp_path_factory.mktemp("kernel"))


def running(kernel: ModuleType | None) -> Any:
    """l1_avoidance running on ``kernel`` (None: the pure-Python reference)."""
    return mock.patch.object(compiled, "KERNEL", kernel)


def test_the_package_kernel_is_built_from_the_current_source() -> None:
    digest = hashlib.sha256(SOURCE.read_bytes()).hexdigest()
    if os.environ.get("CI") == "true":
        # CI must exercise the fast path: the editable install has to have built it.
        assert compiled.KERNEL is not None, "CI=true but the compiled L1 kernel is not importable"
    if compiled.KERNEL is not None:
        assert compiled.KERNEL.source_sha256 == digest, (
            "stale kernel: rebuild (make / hatch_build.py)"
        )
    else:
        assert (
            os.environ.get("ZENFLEET_L1_KERNEL") == "0"
            or importlib.util.find_spec("zenfleet_agent.paper_layers._l1_kernel") is None
        )


def test_the_switch_selects_the_reference(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ZENFLEET_L1_KERNEL", "0")
    assert compiled.load_kernel() is None
    monkeypatch.setenv("ZENFLEET_L1_KERNEL", "1")
    built = importlib.util.find_spec("zenfleet_agent.paper_layers._l1_kernel") is not None
    assert (compiled.load_kernel() is not None) == built


def same(a: Any, b: Any) -> bool:
    """Bit-identical values: the same types, floats equal with the same sign (NaN = NaN)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)
    if isinstance(a, complex):
        return same(a.real, b.real) and same(a.imag, b.imag)
    if isinstance(a, tuple | list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if dataclasses.is_dataclass(a):
        return all(same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    return bool(a == b)


def outcome(call: Callable[[], Any]) -> tuple[str, Any]:
    """("ok", result) or ("raised", exception type) — what the reference does, the kernel must."""
    try:
        return ("ok", call())
    except (ArithmeticError, ValueError) as error:
        return ("raised", type(error))


def assert_same(kernel_call: Callable[[], Any], reference_call: Callable[[], Any]) -> None:
    got, want = outcome(kernel_call), outcome(reference_call)
    assert got[0] == want[0], (got, want)
    if got[0] == "raised":
        assert got[1] is want[1]
    else:
        assert same(got[1], want[1]), (got[1], want[1])


# Floats that stress the IEEE details: ordinary values, signed zeros, tiny and huge magnitudes,
# infinities and NaN.
SPECIAL = st.sampled_from(
    [0.0, -0.0, 1e-300, -1e-300, 5e-324, 1e300, -1e300, 1.7e308, math.inf, -math.inf, math.nan]
)
ordinary = st.floats(-6.0, 6.0)
value = ordinary | SPECIAL | st.floats(allow_nan=True, allow_infinity=True)
threshold = st.floats(0.0, 2.0) | SPECIAL


@st.composite
def scenes(draw: st.DrawFn) -> tuple[list[complex], complex, complex]:
    """Points around a robot centre, some exactly on it, with a rotation (cos φ, −sin φ)."""
    centre = complex(draw(ordinary | SPECIAL), draw(ordinary | SPECIAL))
    phi = draw(st.floats(-10.0, 10.0) | SPECIAL)
    rot = complex(math.cos(phi), -math.sin(phi)) if math.isfinite(phi) else complex(phi, phi)
    near = st.builds(
        lambda dx, dy: complex(centre.real + dx, centre.imag + dy),
        st.floats(-2.0, 2.0) | st.sampled_from([0.0, -0.0]),
        st.floats(-2.0, 2.0) | st.sampled_from([0.0, -0.0]),
    )
    anywhere = st.builds(complex, value, value)
    on_centre = st.just(centre)
    count = draw(st.sampled_from([0, 1, 5, 72, 120, 257, 300]))
    points = draw(st.lists(near | anywhere | on_centre, min_size=min(count, 8), max_size=count))
    return points, centre, rot


def typical_limits(radius: float, goal_m: float | None) -> tuple[float, ...]:
    """The thresholds avoidance_step derives from the default parameters."""
    p = l1.AvoidanceParams()
    half = radius + p.lateral_margin_m
    return (
        radius,
        -radius,
        -0.25 * radius,
        radius + 0.5 * p.lateral_margin_m,
        half,
        p.lateral_fade_m,
        half + p.lateral_fade_m * (1.0 + 1e-6),
        p.influence_m,
        p.influence_m - p.near_m,
        p.floor_m,
        p.min_distance_m,
        p.centre_m,
        max(p.floor_m, p.centre_m),
        math.inf if goal_m is None else goal_m + radius,
        -p.k_rep,
        p.lateral_fade_per_m,
    )


@settings(max_examples=400, deadline=None)
@given(
    scene=scenes(),
    radius=st.floats(0.05, 0.5) | st.sampled_from([0.0, -0.0]),
    goal=st.none() | st.floats(0.0, 5.0),
)
def test_scan_is_the_reference_loop_with_the_default_thresholds(
    kernel: ModuleType,
    scene: tuple[list[complex], complex, complex],
    radius: float,
    goal: float | None,
) -> None:
    points, centre, rot = scene
    args = (points, centre, rot, *typical_limits(radius, goal))
    assert_same(lambda: kernel.scan(*args), lambda: l1.scan_points(*args))


@settings(max_examples=400, deadline=None)
@given(scene=scenes(), limits=st.lists(threshold | value, min_size=16, max_size=16))
def test_scan_is_the_reference_loop_with_any_thresholds(
    kernel: ModuleType, scene: tuple[list[complex], complex, complex], limits: list[float]
) -> None:
    # Zero fades, spans and distance floors take the reference's ZeroDivisionError paths.
    points, centre, rot = scene
    args = (points, centre, rot, *limits)
    assert_same(lambda: kernel.scan(*args), lambda: l1.scan_points(*args))


@settings(max_examples=300, deadline=None)
@given(
    scene=scenes(),
    changes=st.dictionaries(st.integers(0, 15), threshold | value, max_size=4),
)
def test_scan_is_the_reference_loop_with_some_thresholds_changed(
    kernel: ModuleType, scene: tuple[list[complex], complex, complex], changes: dict[int, float]
) -> None:
    points, centre, rot = scene
    limits = [changes.get(i, v) for i, v in enumerate(typical_limits(0.2, 3.0))]
    args = (points, centre, rot, *limits)
    assert_same(lambda: kernel.scan(*args), lambda: l1.scan_points(*args))


# Positions in typical_limits: fade, outside, span, the distance floor, the fade's widening.
FADE, OUTSIDE, SPAN, MIN_D, WIDEN = 5, 6, 8, 10, 15


@pytest.mark.parametrize(
    ("changes", "point"),
    [
        ({FADE: 0.0, WIDEN: 0.0}, 1.0 + 0.21j),  # beside the lane: the fade divides
        ({FADE: 0.2, WIDEN: -0.2, OUTSIDE: 1.0}, 1.0 + 0.21j),  # widened to 0 at x_r = 1
        ({SPAN: 0.0}, 1.0 + 0.0j),  # ahead within reach: the span divides
        ({MIN_D: 0.0}, 0.2 + 0.0j),  # on the rim with no floor: 1/d² with d = 0
        ({MIN_D: 1e-170}, 0.2 + 0.0j),  # d² underflows to 0
        ({}, 1.0 + 0.0j),  # the control: no division by zero
    ],
)
def test_scan_raises_where_the_reference_divides_by_zero(
    kernel: ModuleType, changes: dict[int, float], point: complex
) -> None:
    limits = [changes.get(i, v) for i, v in enumerate(typical_limits(0.2, 3.0))]
    args = ([2 + 0j, point, 0.5 + 0j], 0j, 1 + 0j, *limits)
    assert_same(lambda: kernel.scan(*args), lambda: l1.scan_points(*args))
    if changes:
        with pytest.raises(ZeroDivisionError):
            kernel.scan(*args)


def test_scan_raises_where_abs_overflows(kernel: ModuleType) -> None:
    args = ([1.7e308 + 1.7e308j], 0j, 1 + 0j, *typical_limits(0.2, None))
    with pytest.raises(OverflowError):
        l1.scan_points(*args)
    with pytest.raises(OverflowError):
        kernel.scan(*args)


def test_scan_finds_the_benchmark_scene_exactly(kernel: ModuleType) -> None:
    # A fixed scene (the force sum's 4-way order with a tail, gates, a side point) as a
    # regression anchor beside the random ones.
    pts = [complex(2.0 + 0.3 * math.cos(k), 3.0 + 0.9 * math.sin(3 * k)) for k in range(75)]
    args = (pts, complex(2.0, 3.0), complex(math.cos(0.1), -math.sin(0.1)))
    found = kernel.scan(*args, *typical_limits(0.2, 7.0))
    assert same(found, l1.scan_points(*args, *typical_limits(0.2, 7.0)))
    assert found[5] is not None and found[4]  # it pushes and gates: the whole loop ran


@pytest.mark.parametrize(
    "points",
    [
        [1 + 0j, 2],  # an int among the points
        [1 + 0j, 2.0],  # a float
        (1 + 0j, 2 + 0j),  # a tuple, not a list
    ],
)
def test_scan_declines_inputs_it_does_not_reproduce(kernel: ModuleType, points: Any) -> None:
    args = (points, 0j, 1 + 0j, *typical_limits(0.2, None))
    assert kernel.scan(*args) is None
    numpy_limit = (*typical_limits(0.2, None)[:-1], np.float64(-1.0))
    assert kernel.scan([1 + 0j], 0j, 1 + 0j, *numpy_limit) is None
    assert kernel.scan([1 + 0j], 0j, 1 + 0j, *typical_limits(0.2, None)[:-1], -1) is None


def reference_ring(*args: Any, **kwargs: Any) -> list[complex | None]:
    with running(None):
        return l1.ring_points(*args, **kwargs)


@settings(max_examples=300, deadline=None)
@given(
    ranges=st.lists(st.floats(-1.0, 2.5) | SPECIAL | value, min_size=16, max_size=16),
    angles=st.lists(st.floats(-7.0, 7.0) | SPECIAL, min_size=16, max_size=16),
    pose=st.tuples(ordinary | SPECIAL, ordinary | SPECIAL, st.floats(-10.0, 10.0) | SPECIAL),
    radius=st.floats(0.0, 0.5) | SPECIAL,
    range_m=st.floats(0.0, 3.0) | SPECIAL,
)
def test_ring_points_are_the_reference(
    kernel: ModuleType,
    *,
    ranges: list[float],
    angles: list[float],
    pose: tuple[float, float, float],
    radius: float,
    range_m: float,
) -> None:
    def ring(call: Callable[..., Any]) -> Callable[[], Any]:
        return lambda: call(ranges, angles, pose=pose, radius_m=radius, range_m=range_m)

    with running(kernel):
        assert_same(ring(l1.ring_points), ring(reference_ring))
    assert_same(
        lambda: kernel.ring_points(ranges, angles, pose, radius, range_m), ring(reference_ring)
    )


def test_ring_points_take_the_reference_for_other_inputs(kernel: ModuleType) -> None:
    angles = np.array([2 * math.pi * i / 16 for i in range(16)])
    ranges = np.linspace(0.1, 2.5, 16)
    pose = (1.0, 2.0, 0.3)
    # numpy arrays, ints, a list pose: the kernel declines, ring_points gives the reference's.
    assert kernel.ring_points(ranges, angles, pose, 0.2, 2.0) is None
    assert kernel.ring_points(ranges.tolist(), angles.tolist(), [1.0, 2.0, 0.3], 0.2, 2.0) is None
    assert kernel.ring_points([1] * 16, angles.tolist(), pose, 0.2, 2.0) is None
    want = reference_ring(ranges.tolist(), angles.tolist(), pose=pose, radius_m=0.2, range_m=2.0)
    with running(kernel):
        got = l1.ring_points(ranges, angles, pose=pose, radius_m=0.2, range_m=2.0)
        assert same(got, want) and sum(p is not None for p in got) == 12
        with pytest.raises(ValueError, match="zip"):
            l1.ring_points([1.0] * 15, angles.tolist(), pose=pose, radius_m=0.2, range_m=2.0)


@settings(max_examples=300, deadline=None)
@given(
    scene=scenes(),
    pose_phi=st.floats(-10.0, 10.0),
    radius=st.floats(0.0, 0.5) | SPECIAL,
    window=st.floats(0.0, 2.0) | SPECIAL,
    centre_m=st.floats(0.0, 1.0) | SPECIAL,
    min_d=st.floats(0.0, 0.1) | SPECIAL,
)
def test_corridor_window_is_the_reference(
    kernel: ModuleType,
    *,
    scene: tuple[list[complex], complex, complex],
    pose_phi: float,
    radius: float,
    window: float,
    centre_m: float,
    min_d: float,
) -> None:
    points, centre, _ = scene
    pose = (centre.real, centre.imag, pose_phi)
    params = l1.AvoidanceParams(centre_window_m=window, centre_m=centre_m, min_distance_m=min_d)

    def window_on(choice: ModuleType | None) -> Callable[[], tuple[list[float], list[float]]]:
        def call() -> tuple[list[float], list[float]]:
            with running(choice):
                return l1.corridor_window(points, pose, radius_m=radius, params=params)

        return call

    assert_same(window_on(kernel), window_on(None))


@st.composite
def corridors(draw: st.DrawFn) -> tuple[list[complex], complex, complex]:
    """Points on two noisy walls of a corridor around a robot, at any pose: the fit's valid
    path (the random scenes rarely put 3 points on each side in the window)."""
    x, y = draw(st.floats(-5.0, 5.0)), draw(st.floats(-5.0, 5.0))
    phi = draw(st.floats(-4.0, 4.0))
    axis = phi + draw(st.floats(-0.3, 0.3))
    half = draw(st.floats(0.2, 0.5))
    noise = st.floats(-0.03, 0.03) | st.just(0.0)
    along = draw(st.lists(st.floats(-0.3, 1.0), min_size=2, max_size=20))
    unit = complex(math.cos(axis), math.sin(axis))
    points = [
        complex(x, y) + unit * complex(a, side * half + draw(noise))
        for a in along
        for side in (1.0, -1.0)
    ]
    rot = complex(math.cos(phi), -math.sin(phi))
    return points, complex(x, y), rot


@settings(max_examples=400, deadline=None)
@given(
    scene=scenes() | corridors(),
    radius=st.just(0.2) | threshold | value,
    window=st.just(0.8) | threshold | value,
    lateral=st.just(0.8) | threshold | value,
    max_rms=st.just(0.04) | st.floats(-0.1, 0.1) | threshold | value,
)
def test_fit_walls_is_the_reference(
    kernel: ModuleType,
    *,
    scene: tuple[list[complex], complex, complex],
    radius: float,
    window: float,
    lateral: float,
    max_rms: float,
) -> None:
    points, centre, rot = scene
    args = (points, centre, rot, radius, window, lateral, max_rms)
    assert_same(lambda: kernel.fit_walls(*args), lambda: l1.fit_walls(*args))


def test_fit_walls_fits_a_corridor_as_the_reference_does(kernel: ModuleType) -> None:
    walls = [complex(0.05 * k, side * 0.35) for k in range(-3, 16) for side in (1.0, -1.0)]
    args = (walls, 0.01j, 1 + 0j, 0.2, 0.8, 0.8, 0.04)
    found = kernel.fit_walls(*args)
    assert found is not None and found[0] == 1 and same(found, l1.fit_walls(*args))
    with running(kernel):
        assert l1.corridor_fit(
            walls, 0.01j, 1 + 0j, radius_m=0.2, window_m=0.8, lateral_m=0.8, max_rms_m=0.04
        ) == pytest.approx((0.0, -0.01))
    many = walls * 20  # more points than the kernel keeps on its stack
    assert same(kernel.fit_walls(many, *args[1:]), l1.fit_walls(many, *args[1:]))


def test_fit_walls_declines_inputs_it_does_not_reproduce(kernel: ModuleType) -> None:
    args = ([1 + 0.3j, 1 - 0.3j], 0j, 1 + 0j, 0.2, 0.8, 0.8, 0.04)
    assert kernel.fit_walls(*args) is not None
    assert kernel.fit_walls((1 + 0.3j,), *args[1:]) is None  # a tuple, not a list
    assert kernel.fit_walls([1 + 0.3j, None], *args[1:]) is None
    assert kernel.fit_walls(args[0], 0, *args[2:]) is None
    assert kernel.fit_walls(*args[:-1], np.float64(0.04)) is None


def reference_straddled(*args: Any, **kwargs: Any) -> bool:
    with running(None):
        return l1.straddled(*args, **kwargs)


def typical_passage(radius: float, goal_m: float | None) -> dict[str, float]:
    """The thresholds avoidance_step hands straddled() with the default parameters."""
    p = l1.AvoidanceParams()
    fade = p.lateral_fade_m
    return {
        "inner_m": radius + p.passage_margin_m + fade * (1.0 + 1e-6),
        "outer_m": radius + p.lateral_margin_m + fade * (1.0 + 1e-6),
        "reach_m": radius + p.influence_m,
        "beyond_m": math.inf if goal_m is None else goal_m + radius,
    }


def straddled_calls(
    kernel: ModuleType, points: Any, centre: complex, rot: complex, limits: dict[str, float]
) -> tuple[Callable[[], Any], Callable[[], Any], Callable[[], Any]]:
    """The kernel's function, l1.straddled on the kernel, and the reference, on one input."""
    with_kernel = mock.patch.object(compiled, "KERNEL", kernel)

    def through_l1() -> bool:
        with with_kernel:
            return l1.straddled(points, centre, rot, **limits)

    return (
        lambda: kernel.straddled(points, centre, rot, *limits.values()),
        through_l1,
        lambda: reference_straddled(points, centre, rot, **limits),
    )


@settings(max_examples=400, deadline=None)
@given(
    scene=scenes(),
    radius=st.floats(0.05, 0.5) | st.sampled_from([0.0, -0.0]),
    goal=st.none() | st.floats(0.0, 5.0),
)
def test_straddled_is_the_reference_with_the_default_thresholds(
    kernel: ModuleType,
    scene: tuple[list[complex], complex, complex],
    radius: float,
    goal: float | None,
) -> None:
    points, centre, rot = scene
    compiled, through_l1, reference = straddled_calls(
        kernel, points, centre, rot, typical_passage(radius, goal)
    )
    assert_same(compiled, reference)
    assert_same(through_l1, reference)


@settings(max_examples=400, deadline=None)
@given(scene=scenes(), limits=st.lists(threshold | value, min_size=4, max_size=4))
def test_straddled_is_the_reference_with_any_thresholds(
    kernel: ModuleType, scene: tuple[list[complex], complex, complex], limits: list[float]
) -> None:
    points, centre, rot = scene
    named = dict(zip(["inner_m", "outer_m", "reach_m", "beyond_m"], limits, strict=True))
    compiled, _, reference = straddled_calls(kernel, points, centre, rot, named)
    assert_same(compiled, reference)


@settings(max_examples=300, deadline=None)
@given(
    edges=st.lists(
        st.tuples(st.floats(-0.5, 2.0), st.floats(-0.4, 0.4) | st.sampled_from([0.0, -0.0])),
        max_size=12,
    ),
    phi=st.floats(-4.0, 4.0),
)
def test_straddled_is_the_reference_on_passage_edges(
    kernel: ModuleType, edges: list[tuple[float, float]], phi: float
) -> None:
    # Points in the robot frame near the band edges (the random scenes seldom straddle).
    centre = complex(1.0, -2.0)
    turn = complex(math.cos(phi), math.sin(phi))
    points = [centre + complex(x, y) * turn for x, y in edges]
    rot = complex(math.cos(phi), -math.sin(phi))
    compiled, through_l1, reference = straddled_calls(
        kernel, points, centre, rot, typical_passage(0.2, 3.0)
    )
    assert_same(compiled, reference)
    assert_same(through_l1, reference)


def test_straddled_finds_a_passage_and_only_a_passage(kernel: ModuleType) -> None:
    limits = typical_passage(0.2, None)  # |y_r| in [0.27, 0.35) with the defaults
    both = [1.0 + 0.3j, 1.0 - 0.3j]
    cases = [
        (both, True),
        ([1.0 + 0.3j, 1.0 + 0.31j], False),  # one side only
        ([1.0 + 0.3j, 1.0 - 0.2j], False),  # the right point inside the narrow path
        ([1.0 + 0.3j, 1.0 - 0.4j], False),  # the right point outside the wide path
        ([1.0 + 0.3j, -0.1 - 0.3j], False),  # the right point behind
        ([1.0 + 0.3j, 1.6 - 0.3j], False),  # the right point beyond reach (1.5 m)
    ]
    for points, want in cases:
        compiled, through_l1, reference = straddled_calls(kernel, points, 0j, 1 + 0j, limits)
        assert compiled() is want and through_l1() is want and reference() is want, points
    near_goal = {**limits, "beyond_m": 0.9}  # both edges beyond the goal
    assert kernel.straddled(both, 0j, 1 + 0j, *near_goal.values()) is False


def test_straddled_raises_where_abs_overflows_and_not_after_an_answer(kernel: ModuleType) -> None:
    limits = {"inner_m": 0.0, "outer_m": math.inf, "reach_m": math.inf, "beyond_m": math.inf}
    huge = 1.7e308 + 1.7e308j
    for points in ([huge], [1.0 + 0.3j, huge, 1.0 - 0.3j]):
        compiled, _, reference = straddled_calls(kernel, points, 0j, 1 + 0j, limits)
        with pytest.raises(OverflowError):
            reference()
        with pytest.raises(OverflowError):
            compiled()
    answered = [1.0 + 0.3j, 1.0 - 0.3j, huge]  # both sides found first: no abs of the last
    compiled, _, reference = straddled_calls(kernel, answered, 0j, 1 + 0j, limits)
    assert compiled() is True and reference() is True


@pytest.mark.parametrize(
    "points",
    [
        [1 + 0.3j, 2],  # an int among the points
        [1 + 0.3j, 2.0],  # a float
        (1 + 0.3j, 1 - 0.3j),  # a tuple, not a list
    ],
)
def test_straddled_declines_inputs_it_does_not_reproduce(kernel: ModuleType, points: Any) -> None:
    limits = list(typical_passage(0.2, None).values())
    assert kernel.straddled(points, 0j, 1 + 0j, *limits) is None
    assert kernel.straddled([1 + 0.3j], 0j, 1 + 0j, *limits[:-1], np.float64(9.0)) is None
    assert kernel.straddled([1 + 0.3j], 0j, 1 + 0j, *limits[:-1], 9) is None


ANGLES = [2 * math.pi * i / 16 for i in range(16)]


@settings(max_examples=150, deadline=None)
@given(
    ticks=st.lists(
        st.tuples(
            st.lists(st.floats(0.0, 2.0) | st.sampled_from([0.0, -0.0, math.inf, math.nan])),
            st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-4.0, 4.0)),
        ),
        min_size=1,
        max_size=12,
    ),
    goal=st.none() | st.tuples(st.floats(-3.0, 3.0), st.floats(0.0, 5.0)),
    predicting=st.booleans(),
    centre_m=st.sampled_from([0.3, 0.6]),
)
def test_avoidance_steps_are_the_reference(
    kernel: ModuleType,
    ticks: list[tuple[list[float], tuple[float, float, float]]],
    goal: tuple[float, float] | None,
    predicting: bool,
    centre_m: float,
) -> None:
    # Whole L1 ticks, prediction and corridors included: every state and output field equal.
    prediction = PredictionParams() if predicting else PredictionParams(horizons_s=())
    params = l1.AvoidanceParams(prediction=prediction, centre_m=centre_m)

    def run() -> list[tuple[l1.AvoidanceState, l1.AvoidanceOutput]]:
        state, seen = l1.AvoidanceState(), []
        for sensed, pose in ticks:
            ranges = (sensed + [2.0] * 16)[:16]
            ring = l1.ring_points(ranges, ANGLES, pose=pose, radius_m=0.2, range_m=2.0)
            bearing = None if goal is None else goal[0]
            distance = None if goal is None else goal[1]
            state, out = l1.avoidance_step(
                state,
                ring=ring,
                pose=pose,
                radius_m=0.2,
                goal_bearing_rad=bearing,
                goal_distance_m=distance,
                dt_s=0.05,
                params=params,
            )
            seen.append((state, out))
        return seen

    with running(kernel):
        got = run()
    with running(None):
        want = run()
    assert same(got, want)


def test_a_passage_tick_is_the_reference(kernel: ModuleType) -> None:
    # Echoes 0.6 m out on the sensors at ±22.5°: |y_r| ≈ 0.31 m, in the wide path's margin on
    # both sides but outside the narrow one, so L1 straddles and scans again (and frees the
    # robot, which the wide path alone would turn away).
    ranges = [2.0] * 16
    ranges[1] = ranges[15] = 0.6
    pose = (0.0, 0.0, 0.0)

    def tick(params: l1.AvoidanceParams) -> tuple[l1.AvoidanceState, l1.AvoidanceOutput]:
        ring = l1.ring_points(ranges, ANGLES, pose=pose, radius_m=0.2, range_m=2.0)
        return l1.avoidance_step(
            l1.AvoidanceState(),
            ring=ring,
            pose=pose,
            radius_m=0.2,
            goal_bearing_rad=0.0,
            goal_distance_m=5.0,
            dt_s=0.05,
            params=params,
        )

    params = l1.AvoidanceParams()
    with running(kernel):
        got = tick(params)
        wide = tick(dataclasses.replace(params, passage_margin_m=params.lateral_margin_m))
    with running(None):
        want = tick(params)
    assert same(got, want)
    assert not got[1].engaged and wide[1].engaged  # the narrow path was taken


# ---- Eq. 12-25's scalar math: L1's steer, L2's goal_step, L0's motion_step.

angle = st.floats(-10.0, 10.0) | SPECIAL | value
side_of = st.sampled_from([-1, 0, 1])


@settings(max_examples=500, deadline=None)
@given(
    force=st.tuples(value, value) | st.tuples(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0)),
    phi=angle,
    side=side_of,
    memory=st.tuples(value, value, value, value)
    | st.tuples(*[st.floats(-2.0, 2.0)] * 4)
    | st.tuples(value, value, st.sampled_from([0.0, -0.0]), st.sampled_from([0.0, -0.0])),
    bearing=st.none() | angle,
    floor=st.floats(0.0, 1.0) | SPECIAL,
    bias=st.just(math.radians(35.0)) | threshold | value,
    switch=st.just(0.35) | threshold | value,
    gains=st.tuples(st.sampled_from([0.05, 0.0, -0.0]) | threshold, threshold, threshold, value)
    | st.just((0.05, 4.0, 4.0, 2.0)),
)
def test_steer_is_the_reference(
    kernel: ModuleType,
    *,
    force: tuple[float, float],
    phi: float,
    side: int,
    memory: tuple[float, float, float, float],
    bearing: float | None,
    floor: float,
    bias: float,
    switch: float,
    gains: tuple[float, float, float, float],
) -> None:
    # ±0, infinities and NaN everywhere; dt = 0 takes the reference's ZeroDivisionError, an
    # infinite bias its ValueError.
    args = (*force, phi, side, *memory, bearing, floor, bias, switch, *gains)
    assert_same(lambda: kernel.steer(*args), lambda: l1.steer(*args))


def test_steer_raises_where_the_reference_does(kernel: ModuleType) -> None:
    base = (-3.0, 0.5, 0.1, 1, 0.1, 0.2, 0.9, 0.1, 0.0, 0.5, 0.6, 0.35, 0.05, 4.0, 4.0, 2.0)
    for position, bad, error in [
        (12, 0.0, ZeroDivisionError),
        (10, math.inf, ValueError),  # target = side·(π/2 + inf·floor): cos(inf)
    ]:
        args = (*base[:position], bad, *base[position + 1 :])
        with pytest.raises(error):
            l1.steer(*args)
        with pytest.raises(error):
            kernel.steer(*args)
    assert same(kernel.steer(*base), l1.steer(*base))


def test_steer_declines_inputs_it_does_not_reproduce(kernel: ModuleType) -> None:
    base = (-3.0, 0.5, 0.1, 1, 0.1, 0.2, 0.9, 0.1, 0.0, 0.5, 0.6, 0.35, 0.05, 4.0, 4.0, 2.0)
    assert kernel.steer(*base) is not None
    for position, other in [(0, -3), (3, 2), (3, 1.0), (3, True), (8, 1), (15, np.float64(2.0))]:
        assert kernel.steer(*base[:position], other, *base[position + 1 :]) is None, position


memory_value = value | st.floats(-2.0, 2.0)
goal_states = st.builds(
    l2.GoalState,
    u_r=value,
    u_phi=value,
    e_r=memory_value,
    e_phi=memory_value,
    g_r=memory_value,
    g_phi=memory_value,
    active=st.booleans(),
)
position = st.floats(-5.0, 5.0) | SPECIAL
gain = st.floats(0.0, 10.0) | threshold | value
step_s = st.just(0.05) | st.sampled_from([0.0, -0.0, 1e-300]) | threshold


def goal_on(choice: ModuleType | None, *args: Any, **kwargs: Any) -> Callable[[], Any]:
    def call() -> Any:
        with running(choice):
            return l2.goal_step(*args, **kwargs)

    return call


@settings(max_examples=500, deadline=None)
@given(
    state=goal_states,
    pose=st.tuples(position, position, angle),
    goal=st.tuples(position, position),
    dt=step_s,
    params=st.builds(l2.GoalParams, k_att=gain, D_r_per_s=gain, D_phi_per_s=gain, u_limit=gain)
    | st.just(l2.GoalParams()),
)
def test_goal_step_is_the_reference(
    kernel: ModuleType,
    *,
    state: l2.GoalState,
    pose: tuple[float, float, float],
    goal: tuple[float, float],
    dt: float,
    params: l2.GoalParams,
) -> None:
    kwargs = {"pose": pose, "goal": goal, "dt_s": dt, "params": params}
    assert_same(goal_on(kernel, state, **kwargs), goal_on(None, state, **kwargs))


def test_goal_step_at_the_goal_and_on_declined_inputs(kernel: ModuleType) -> None:
    kwargs: dict[str, Any] = {"pose": (1.0, 2.0, 0.3), "dt_s": 0.05, "params": l2.GoalParams()}
    at_goal = goal_on(kernel, l2.GoalState(active=True), goal=(1.0, 2.0), **kwargs)()
    assert same(at_goal, (l2.GoalState(), 0.0, 0.0))
    args = (1.0, 2.0, 0.3, 4.0, 2.0, 1.0, 0.05, 4.0, 4.0, 2.0, True, 0.1, 0.2, 0.3, 0.4)
    assert len(kernel.goal_step(*args)) == 8
    for at, other in [(3, 4), (10, 1), (11, np.float64(0.1)), (6, None)]:
        assert kernel.goal_step(*args[:at], other, *args[at + 1 :]) is None, at
    # Not active: the memory is not read, so it need not be a float.
    assert len(kernel.goal_step(*args[:10], False, None, None, None, None)) == 8
    for goal in [(4, 2.0), (np.float64(4.0), 2.0)]:  # declined: the reference's answer
        assert_same(
            goal_on(kernel, l2.GoalState(), goal=goal, **kwargs),
            goal_on(None, l2.GoalState(), goal=goal, **kwargs),
        )
    with pytest.raises(ZeroDivisionError):
        goal_on(kernel, l2.GoalState(), goal=(4.0, 2.0), **{**kwargs, "dt_s": 0.0})()


def reference_motion(args: tuple[Any, ...]) -> tuple[float, ...]:
    """l0_motion.motion_step's pure-Python reference on the kernel's positional arguments, its
    result flattened."""
    x_ref, y_ref, s_r, s_phi, x, y, phi, v_r, v_l, v_ref, phi_ref, base, dt, d_r, d_phi, lead = args
    with running(None):
        motion, (u1, u2) = l0.motion_step(
            l0.MotionState(x_ref, y_ref, s_r, s_phi),
            pose=(x, y, phi),
            applied_wheels_mps=(v_r, v_l),
            v_ref_mps=v_ref,
            phi_ref_rad=phi_ref,
            wheel_base_m=base,
            dt_s=dt,
            params=l0.MotionParams(D_r_per_s=d_r, D_phi_per_s=d_phi, max_lead_m=lead),
        )
    return (*motion, u1, u2)


@settings(max_examples=500, deadline=None)
@given(
    memory=st.tuples(position, position, memory_value, memory_value),
    pose=st.tuples(position, position, angle),
    wheels=st.tuples(value | st.floats(-0.5, 0.5), value | st.floats(-0.5, 0.5)),
    command=st.tuples(value | st.floats(0.0, 0.5), angle),
    base=st.just(0.3) | threshold,
    dt=step_s,
    gains=st.tuples(gain, gain, st.just(0.05) | threshold | value),
)
def test_motion_step_is_the_reference(
    kernel: ModuleType,
    *,
    memory: tuple[float, float, float, float],
    pose: tuple[float, float, float],
    wheels: tuple[float, float],
    command: tuple[float, float],
    base: float,
    dt: float,
    gains: tuple[float, float, float],
) -> None:
    # A negative lead limit with the reference point on the robot divides by zero, as L0 does.
    args = (*memory, *pose, *wheels, *command, base, dt, *gains)
    assert_same(lambda: kernel.motion_step(*args), lambda: reference_motion(args))


def test_motion_step_raises_and_declines_as_the_reference(kernel: ModuleType) -> None:
    args = (1.0, 2.0, 0.01, 0.02, 1.0, 2.0, 0.3, 0.3, 0.2, 0.4, 0.5, 0.3, 0.05, 8.0, 8.0, 0.05)
    assert same(kernel.motion_step(*args), reference_motion(args))
    still = (*args[:9], 0.0, *args[10:15], -1.0)  # no lead, a negative limit: 1/0
    for bad, error in [
        (still, ZeroDivisionError),
        ((*args[:10], math.inf, *args[11:]), ValueError),
    ]:
        with pytest.raises(error):
            reference_motion(bad)
        with pytest.raises(error):
            kernel.motion_step(*bad)
    for at, other in [(0, 1), (7, np.float64(0.3)), (15, None)]:
        assert kernel.motion_step(*args[:at], other, *args[at + 1 :]) is None, at


fraction = st.floats(0.0, 1.0) | SPECIAL


@settings(max_examples=600, deadline=None)
@given(
    oa=st.tuples(st.booleans(), angle, fraction, fraction | st.floats(0.0, 3.0), angle, angle),
    dphi_dtg=angle,
    phi=angle,
    weight=fraction,
    previous=st.none() | angle,
    release=st.just(1.0) | fraction | value,
    urgent=st.just(2.0) | fraction | value,
    heading=st.tuples(st.just(0.4) | fraction, st.just(math.inf) | threshold | value, step_s),
    speeds=st.tuples(st.just(0.4) | threshold, st.just(0.5) | threshold, st.none() | position),
    shaping=st.tuples(st.just(1.0) | gain, st.floats(0.0, 2.0) | SPECIAL, st.just(0.6) | threshold),
    limits=st.tuples(st.just(0.04) | threshold, st.just(0.25) | fraction),
)
def test_arbitration_step_is_the_reference(
    kernel: ModuleType,
    *,
    oa: tuple[bool, float, float, float, float, float],
    dphi_dtg: float,
    phi: float,
    weight: float,
    previous: float | None,
    release: float,
    urgent: float,
    heading: tuple[float, float, float],
    speeds: tuple[float, float, float | None],
    shaping: tuple[float, float, float],
    limits: tuple[float, float],
) -> None:
    # The weight's release, the urgent floor, a finite heading rate, no goal, the slow-down
    # band (slow = stop: the reference's division is never reached), ±0, infinities, NaN.
    args = (*oa, dphi_dtg, phi, weight, previous, release, urgent, *heading, *speeds)
    args = (*args, *shaping, *limits)
    assert_same(lambda: kernel.arbitration_step(*args), lambda: arbitration.arbitration_step(*args))


def test_arbitration_step_is_the_reference_on_a_grid_of_special_values(kernel: ModuleType) -> None:
    # The min/max of NaN and ±0 (Python's keep the first argument), which random draws seldom
    # combine: a NaN cruise under a goal, a NaN rate or previous φ_ref, d_ahead on the band.
    nan, inf = math.nan, math.inf
    for cruise, goal_m, d_ahead, rate, previous, floor in itertools.product(
        [nan, inf, -0.0, 0.4],
        [None, nan, -0.0, 1.0],
        [nan, 0.04, 0.5, inf],
        [inf, 1.5, nan],
        [None, 0.3, nan],
        [nan, -0.0, 2.5],
    ):
        args = (True, 0.2, 0.8, floor, 0.5, 0.0, -0.3, 0.1, 0.4, previous, 1.0, 2.0, 0.4, rate)
        args = (*args, 0.05, cruise, 0.5, goal_m, 1.0, d_ahead, 0.6, 0.04, 0.25)
        assert_same(
            partial(kernel.arbitration_step, *args), partial(arbitration.arbitration_step, *args)
        )


def test_arbitration_step_declines_inputs_it_does_not_reproduce(kernel: ModuleType) -> None:
    args = (True, 0.2, 0.8, 0.1, 0.5, 0.0, -0.3, 0.1, 0.4, 0.05, 1.0, 2.0, 0.4, 1.5, 0.05)
    args = (*args, 0.4, 0.5, 3.0, 1.0, 0.5, 0.6, 0.04, 0.25)
    found = kernel.arbitration_step(*args)
    assert same(found, arbitration.arbitration_step(*args))
    assert found[2] < found[3]  # slowed by the obstacle and the turn, below the cap
    for at, other in [(0, 1), (1, 0), (9, np.float64(0.05)), (17, 3), (22, None)]:
        assert kernel.arbitration_step(*args[:at], other, *args[at + 1 :]) is None, at


def reference_remember(
    ring: Any, memory: Any, sensors: int, slot: int, ticks: int
) -> tuple[Any, int, list[complex]]:
    """l1_avoidance.remember and the flattened points, as avoidance_step uses them."""
    state = l1.AvoidanceState(memory=memory, sensors=sensors, slot=slot)
    kept, following = l1.remember(state, ring, ticks)
    return kept, following, list(itertools.chain.from_iterable(kept))


echo = st.builds(complex, ordinary | SPECIAL, ordinary | SPECIAL)


@settings(max_examples=500, deadline=None)
@given(
    ring=st.lists(st.none() | echo, max_size=20),
    as_tuple=st.booleans(),
    memory=st.none()
    | st.lists(st.lists(echo, max_size=6).map(tuple), min_size=1, max_size=10).map(tuple),
    sensors=st.integers(0, 20),
    slot=st.integers(-3, 12),
    ticks=st.integers(-1, 10),
)
def test_remember_is_the_reference(
    kernel: ModuleType,
    *,
    ring: list[complex | None],
    as_tuple: bool,
    memory: tuple[tuple[complex, ...], ...] | None,
    sensors: int,
    slot: int,
    ticks: int,
) -> None:
    echoes: Any = tuple(ring) if as_tuple else ring
    found = kernel.remember(echoes, memory, sensors, slot, ticks)
    if found is None:  # declined: only where the reference raises or indexes from the end
        fresh = memory is None or sensors != len(ring)
        assert ticks < 1 or (not fresh and memory is not None and not 0 <= slot < len(memory))
        return
    assert same(found, reference_remember(echoes, memory, sensors, slot, ticks))
    assert found[0][0 if memory is None or sensors != len(ring) else slot] == tuple(
        p for p in ring if p is not None
    )


def test_remember_declines_inputs_it_does_not_reproduce(kernel: ModuleType) -> None:
    memory = ((1 + 0j,), (), (2 + 0j, 3 + 0j))
    ring = [None, 4 + 0j]
    assert same(kernel.remember(ring, memory, 2, 1, 3), reference_remember(ring, memory, 2, 1, 3))
    for args in [
        (iter(ring), memory, 2, 1, 3),  # not a list or tuple
        (ring, list(memory), 2, 1, 3),  # the memory not a tuple
        (ring, ((1 + 0j,), [], ()), 2, 1, 3),  # a slot not a tuple
        (ring, memory, 2.0, 1, 3),  # sensors not an int
        (ring, memory, 2, -1, 3),  # a slot counted from the end
        (ring, memory, 2, 3, 3),  # past the end: the reference's IndexError
        (ring, memory, 2, True, 3),
        (ring, None, 2, 1, 0),  # no slot: the reference's IndexError
    ]:
        assert kernel.remember(*args) is None, args


SENSORS = np.array(ANGLES)
PLATFORM = Platform(
    radius_m=0.2,
    wheel_base_m=0.3,
    max_wheel_speed_mps=0.5,
    sensor_angles_rad=SENSORS,
    sensor_range_m=2.0,
    sensor_fov_rad=math.radians(20.0),
    dt_s=0.05,
)


@settings(max_examples=100, deadline=None)
@given(
    ticks=st.lists(
        st.tuples(
            st.lists(st.floats(0.0, 2.0) | st.sampled_from([0.0, -0.0, math.inf]), max_size=16),
            st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-4.0, 4.0)),
            st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)),
            st.sampled_from([Enables(), Enables(oa=False), Enables(dtg=False)]),
        ),
        min_size=1,
        max_size=15,
    ),
    goal=st.none() | st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)),
    static=st.booleans(),
)
def test_paper_steps_are_the_reference(
    kernel: ModuleType,
    ticks: list[tuple[list[float], tuple[float, float, float], tuple[float, float], Enables]],
    goal: tuple[float, float] | None,
    static: bool,
) -> None:
    # Whole paper (and paper-static) ticks, L0, L1 and L2 on the kernel or all on the
    # reference: every state and output field equal.
    controller = PaperController(PLATFORM, static_params() if static else None)

    def run() -> list[Any]:
        state, seen = controller.initial_state(), []
        for k, (sensed, pose, wheels, enables) in enumerate(ticks):
            obs = Observation(
                tick=k,
                t_s=0.05 * k,
                pose=pose,
                wheels_mps=wheels,
                ranges_m=np.array((sensed + [2.0] * 16)[:16]),
                goal=goal,
                goal_tolerance_m=0.1,
                enables=enables,
            )
            state, out = controller.step(state, obs)
            seen.append((state, out))
        return seen

    with running(kernel):
        got = run()
    with running(None):
        want = run()
    assert same(got, want)


# ---- openings.footprints (the openings completion's per-sensor loop)


def reference_footprints(*args: Any, **kwargs: Any) -> list[openings.Footprint]:
    with running(None):
        return openings.footprints(*args, **kwargs)


# Readings that make walls with gaps (echoes within the flank reach, free cones at the range)
# most of the time, and anything else now and then.
ring_readings = (
    st.floats(0.05, 1.2) | st.just(2.0) | st.floats(0.0, 2.5) | st.floats(-1.0, 3.0) | SPECIAL
)


@settings(max_examples=400, deadline=None)
@given(
    ranges=st.lists(ring_readings, min_size=3, max_size=24)
    | st.lists(ring_readings, min_size=16, max_size=16),
    uneven=st.booleans(),
    pose=st.tuples(ordinary | SPECIAL, ordinary | SPECIAL, st.floats(-10.0, 10.0)),
    radius=st.floats(0.0, 0.5) | SPECIAL,
    range_m=st.just(2.0) | st.floats(0.5, 3.0) | SPECIAL,
    params=st.just(openings.OpeningParams())
    | st.builds(
        openings.OpeningParams,
        flank_max_m=threshold,
        depth_m=threshold,
        grazing_rad=st.floats(0.0, 3.2) | SPECIAL,
        cone_fraction=st.floats(0.0, 1.0),
        flank_max_rad=st.floats(0.0, 3.2),
    ),
    others=st.lists(
        st.tuples(st.builds(complex, ordinary | SPECIAL, ordinary | SPECIAL), threshold),
        max_size=3,
    ),
)
def test_footprints_are_the_reference(
    kernel: ModuleType,
    *,
    ranges: list[float],
    uneven: bool,
    pose: tuple[float, float, float],
    radius: float,
    range_m: float,
    params: openings.OpeningParams,
    others: list[tuple[complex, float]],
) -> None:
    count = len(ranges)
    angles = [
        2 * math.pi * i / count + (0.3 * math.sin(7 * i) if uneven else 0.0) for i in range(count)
    ]
    geometry = openings.ring_geometry(angles, fov_rad=math.radians(20.0), params=params)
    ring = reference_ring(ranges, angles, pose=pose, radius_m=radius, range_m=range_m)

    def call(function: Callable[..., Any]) -> Callable[[], Any]:
        return lambda: function(
            ranges,
            ring=ring,
            geometry=geometry,
            pose=pose,
            radius_m=radius,
            range_m=range_m,
            params=params,
            others=others,
        )

    with running(kernel):
        assert_same(call(openings.footprints), call(reference_footprints))
    found = outcome(call(reference_footprints))
    event(f"footprints: {len(found[1]) if found[0] == 'ok' else 'raised'}"[:16])


def test_footprints_find_a_gap_in_a_wall_as_the_reference_does(kernel: ModuleType) -> None:
    # A wall 0.9 m ahead with a gap straight ahead, and one more seen past a parked robot.
    ranges = [2.0] + [0.9] + [2.0] * 13 + [0.9]
    pose = (1.0, 2.0, 0.3)
    params = openings.OpeningParams()
    geometry = openings.ring_geometry(ANGLES, fov_rad=math.radians(20.0), params=params)
    ring = reference_ring(ranges, ANGLES, pose=pose, radius_m=0.2, range_m=2.0)
    kwargs = {"ring": ring, "geometry": geometry, "pose": pose, "radius_m": 0.2, "range_m": 2.0}
    want = reference_footprints(ranges, params=params, **kwargs)
    with running(kernel):
        got = openings.footprints(ranges, params=params, **kwargs)
    assert len(want) == 1 and same(got, want)
    assert all(type(fp) is openings.Footprint for fp in got)


def test_footprints_decline_inputs_they_do_not_reproduce(kernel: ModuleType) -> None:
    params = openings.OpeningParams()
    geometry = openings.ring_geometry(ANGLES, fov_rad=math.radians(20.0), params=params)
    ranges = [2.0, 0.9] + [2.0] * 13 + [0.9]
    ring = reference_ring(ranges, ANGLES, pose=(0.0, 0.0, 0.0), radius_m=0.2, range_m=2.0)
    orders, mounts, edges = geometry
    limits = (0j, 1 + 0j, 0.2, 2.0, 0.4, 1.2, 0.3)
    assert kernel.footprints(ranges, ring, orders, mounts, edges, *limits, []) is not None
    bad_orders = (((16,), (1,)), *orders[1:])  # an index out of the ring
    for args in (
        ([1, *ranges[1:]], ring, orders, mounts, edges),  # an int reading
        (ranges, tuple(ring), orders, mounts, edges),  # the ring not a list
        (ranges, ring[:-1], orders, mounts, edges),  # lengths differ
        (ranges, ring, bad_orders, mounts, edges),
        (ranges, ring, orders, mounts[:-1], edges),
    ):
        assert kernel.footprints(*args, *limits, []) is None
    assert kernel.footprints(ranges, ring, orders, mounts, edges, *limits, [(0j, 1)]) is None
