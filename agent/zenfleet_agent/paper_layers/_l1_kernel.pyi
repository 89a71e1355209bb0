"""Types of the compiled kernel (_l1_kernel.c): see l1_avoidance.py's references of the same
names. Each returns None for an input it does not take exactly (the caller then runs the
reference)."""

source_sha256: str

def scan(
    points: list[complex],
    centre: complex,
    rot: complex,
    radius: float,
    behind_back: float,
    behind: float,
    lane: float,
    half: float,
    fade: float,
    outside: float,
    influence: float,
    span: float,
    floor_m: float,
    min_d: float,
    centre_m: float,
    close: float,
    beyond: float,
    neg_k: float,
    /,
) -> (
    tuple[float, float, float, float, list[tuple[float, float]], tuple[float, float] | None] | None
): ...
def ring_points(
    ranges: object,
    angles: object,
    pose: object,
    radius_m: object,
    range_m: object,
    /,
) -> list[complex | None] | None: ...
def corridor_window(
    points: object,
    centre: complex,
    rot: complex,
    radius_m: float,
    window_x: float,
    window_d: float,
    min_d: float,
    /,
) -> tuple[list[float], list[float]] | None: ...
def straddled(
    points: list[complex],
    centre: complex,
    rot: complex,
    inner_m: float,
    outer_m: float,
    reach_m: float,
    beyond_m: float,
    /,
) -> bool | None: ...
