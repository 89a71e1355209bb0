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
def steer(
    f_x: float,
    f_y: float,
    phi: float,
    side: int,
    e_r: float,
    e_phi: float,
    f_r: float,
    f_phi: float,
    goal_bearing: float | None,
    floor: float,
    floor_bias: float,
    side_switch: float,
    dt: float,
    d_r: float,
    d_phi: float,
    u_limit: float,
    /,
) -> tuple[float, float, int, float, float, float, float, float, float, float] | None: ...
def goal_step(
    x: float,
    y: float,
    phi: float,
    goal_x: float,
    goal_y: float,
    k_att: float,
    dt: float,
    d_r: float,
    d_phi: float,
    u_limit: float,
    active: bool,
    g_r: float,
    g_phi: float,
    e_r: float,
    e_phi: float,
    /,
) -> tuple[float, ...] | None: ...
def motion_step(
    x_ref: float,
    y_ref: float,
    sigma_r_prev: float,
    sigma_phi_prev: float,
    x: float,
    y: float,
    phi: float,
    v_right: float,
    v_left: float,
    v_ref: float,
    phi_ref: float,
    wheel_base: float,
    dt: float,
    d_r: float,
    d_phi: float,
    max_lead: float,
    /,
) -> tuple[float, float, float, float, float, float] | None: ...
