"""Desired motions: derivatives consistent, thesis formulas, default motion inside the limits."""

import numpy as np
import pytest

from replearn import ReplearnError, load_robot
from replearn.motion.trajectory import (
    THESIS_TRAJECTORIES,
    Trajectory,
    default_motion,
    named_trajectory,
    polynomial,
    sinusoid,
    thesis_trajectory,
    time_grid,
)

THESIS_ARMS = ["two_link_ch4", "two_link_ch5", "two_link_ch8", "two_link_ch10", "one_link_ch6"]
DEFAULT_MOTION_ROBOTS = ["panda", "ur5", "kinova", "z1", "xarm7", *THESIS_ARMS]


def finite_difference(f: np.ndarray, dt: float) -> np.ndarray:
    """Second-order accurate derivative along axis 0 (central inside, one-sided at the ends)."""
    return np.gradient(f, dt, axis=0, edge_order=2)


def assert_derivatives(traj: Trajectory) -> None:
    """V and a are the time derivatives of q and v (to the O(dt^2) of the differences)."""
    dt = traj.dt
    for f, df, label in ((traj.q, traj.v, "v"), (traj.v, traj.a, "a")):
        scale = max(1.0, float(np.abs(df).max()))
        err = np.abs(finite_difference(f, dt) - df).max()
        # The difference error is about dt^2 |f'''| / 3: 1e-6 relative at dt = 1 ms for motions
        # of a few rad/s; a wrong factor or sign is off by order 1.
        assert err < 2e-4 * scale, f"{traj.name}: {label} is not the derivative (error {err:.2e})"


# -- the builders -------------------------------------------------------------------------


def test_time_grid_is_uniform_and_ends_at_duration():
    t = time_grid(0.5, 1e-3)
    assert t.shape == (501,)
    assert t[0] == 0.0 and t[-1] == pytest.approx(0.5)
    assert np.allclose(np.diff(t), 1e-3)


def test_polynomial_values_and_derivatives():
    coeffs = [[0.1, -0.5, 2.0, -1.0], [0.0, 0.0, 0.0, 0.0, 0.7]]
    traj = polynomial(coeffs, 1.5, 1e-3)
    t = traj.t
    expected = np.stack([0.1 - 0.5 * t + 2 * t**2 - t**3, 0.7 * t**4], 1)
    assert traj.dof == 2 and traj.steps == 1500
    np.testing.assert_allclose(traj.q, expected, atol=1e-12)
    assert_derivatives(traj)


def test_sinusoid_values_and_derivatives():
    traj = sinusoid([0.2, -1.0, 0.0], [0.5, 1.0, 0.3], [0.5, 1.0, 2.0], [0.0, 0.3, 1.0], 2.0)
    t = traj.t
    np.testing.assert_allclose(traj.q[:, 1], -1.0 + np.sin(2 * np.pi * t + 0.3), atol=1e-12)
    assert_derivatives(traj)


def test_sinusoid_without_phase_starts_at_offset():
    traj = sinusoid([0.2, -0.4], [0.5, 0.1], [1.0, 1.0], duration=1.0)
    np.testing.assert_allclose(traj.q[0], [0.2, -0.4], atol=1e-15)


# -- the thesis trajectories, against the formulas of docs/cases.md -----------------------------

CASES_FORMULAS = {
    "ch4": lambda t: np.stack([np.sin(np.pi * t), np.cos(np.pi * t)], 1),
    "ch6": lambda t: (1.25 * t**3 - 0.9375 * t**4 + 0.1875 * t**5)[:, None],
    "ch8": lambda t: np.stack([0.5 * t**2 + 2 * np.sin(2.5 * t), t + np.sin(5 * t)], 1),
    "ch10": lambda t: np.stack(
        [3 * t**2 - 2 * t**3 + 0.375 * t**4, 4.5 * t**2 - 3 * t**3 + 0.5625 * t**4], 1
    ),
}
#: durations docs/cases.md gives (ch6: 2.5 s, ch10: 2 s) or that we chose (ch4, ch8: 2 s).
CASES_DURATIONS = {"ch4": 2.0, "ch6": 2.5, "ch8": 2.0, "ch10": 2.0}


@pytest.mark.parametrize("name", sorted(CASES_FORMULAS))
def test_thesis_trajectory_matches_cases_md(name):
    assert set(THESIS_TRAJECTORIES) == set(CASES_FORMULAS)
    traj = thesis_trajectory(name)
    assert traj.name == name
    assert traj.duration == pytest.approx(CASES_DURATIONS[name])
    assert traj.dt == pytest.approx(1e-3)
    np.testing.assert_allclose(traj.q, CASES_FORMULAS[name](traj.t), atol=1e-12)
    assert_derivatives(traj)


def test_thesis_trajectory_other_duration_and_dt():
    traj = thesis_trajectory("ch8", duration=1.0, dt=2e-3)
    assert traj.steps == 500 and traj.duration == pytest.approx(1.0)
    np.testing.assert_allclose(traj.q, CASES_FORMULAS["ch8"](traj.t), atol=1e-12)


def test_unknown_thesis_trajectory():
    with pytest.raises(ReplearnError, match="unknown thesis trajectory"):
        thesis_trajectory("ch99")


# -- the default motion -------------------------------------------------------------------


@pytest.fixture(scope="module", params=DEFAULT_MOTION_ROBOTS)
def robot(request):
    return load_robot(request.param)


def test_default_motion_derivatives(robot):
    assert_derivatives(default_motion(robot))


def test_default_motion_rests_at_both_ends_and_moves_every_joint(robot):
    traj = default_motion(robot)
    assert traj.dof == robot.dof
    np.testing.assert_allclose(traj.q[0], robot.reference, atol=1e-12)
    np.testing.assert_allclose(traj.q[-1], robot.reference, atol=1e-9)
    np.testing.assert_allclose(traj.v[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(traj.v[-1], 0.0, atol=1e-9)
    travel = np.abs(traj.q - traj.q[0]).max(axis=0)
    assert np.all(travel > 0.05), f"{robot.name}: joints barely move, travel {travel}"


def test_default_motion_inside_position_and_velocity_limits(robot):
    traj = default_motion(robot)
    lim = robot.limits
    lo, hi = traj.q.min(axis=0), traj.q.max(axis=0)
    bounded = np.isfinite(lim.lower) & np.isfinite(lim.upper)
    q0 = traj.q[0]
    for j in np.flatnonzero(bounded):
        assert lim.lower[j] - 1e-12 <= lo[j] and hi[j] <= lim.upper[j] + 1e-12
        middle, half_inner = (
            0.5 * (lim.lower[j] + lim.upper[j]),
            0.3 * (lim.upper[j] - lim.lower[j]),
        )
        inner_lo, inner_hi = middle - half_inner, middle + half_inner
        # Inside the inner 60 % of the range; a start outside it may only head inwards.
        allowed_lo, allowed_hi = min(inner_lo, q0[j]), max(inner_hi, q0[j])
        assert allowed_lo - 1e-12 <= lo[j] and hi[j] <= allowed_hi + 1e-12, (
            f"{robot.name} joint {j}: [{lo[j]:.3f}, {hi[j]:.3f}] leaves "
            f"[{allowed_lo:.3f}, {allowed_hi:.3f}]"
        )
    speed = np.abs(traj.v).max(axis=0)
    assert np.all(speed <= 0.5 * lim.velocity + 1e-12), (
        f"{robot.name}: peak speed {speed} above half the limit {0.5 * lim.velocity}"
    )


def test_default_motion_respects_a_tight_velocity_limit():
    robot = load_robot("two_link_ch4")
    traj = default_motion(robot, duration=1.0)
    # 0.5 rad in 1 s peaks at 0.5 pi / 1 = 1.57 rad/s; 20 rad/s is no constraint here.
    assert np.abs(traj.v).max() == pytest.approx(0.5 * np.pi, rel=1e-3)
    slow = default_motion(robot, duration=0.2)
    assert np.abs(slow.v).max() <= 0.5 * robot.limits.velocity.min() + 1e-12
    assert np.abs(slow.q - slow.q[0]).max() > 0.05


# -- bad input ------------------------------------------------------------------------------


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan"), float("inf")])
def test_bad_dt(dt):
    with pytest.raises(ReplearnError, match="dt"):
        time_grid(1.0, dt)
    with pytest.raises(ReplearnError, match="dt"):
        thesis_trajectory("ch4", dt=dt)
    with pytest.raises(ReplearnError, match="dt"):
        default_motion(load_robot("two_link_ch4"), dt=dt)


@pytest.mark.parametrize("duration", [0.0, -2.0, float("nan"), float("inf"), 1e-3])
def test_bad_duration(duration):
    with pytest.raises(ReplearnError, match="duration"):
        time_grid(duration, 1e-3)
    with pytest.raises(ReplearnError, match="duration"):
        polynomial([[0.0, 1.0]], duration, 1e-3)
    with pytest.raises(ReplearnError, match="duration"):
        sinusoid([0.0], [1.0], [1.0], duration=duration)


def test_trajectory_checks_its_arrays():
    t = np.linspace(0, 1, 11)
    q = np.zeros((11, 2))
    with pytest.raises(ReplearnError, match="must all be"):
        Trajectory(t, q, np.zeros((11, 3)), q)
    with pytest.raises(ReplearnError, match="one entry per sample"):
        Trajectory(t[:-1], q, q, q)
    bad = q.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ReplearnError, match="NaN"):
        Trajectory(t, q, bad, q)


def test_trajectory_of_the_wrong_size_for_the_robot():
    panda = load_robot("panda")
    with pytest.raises(ReplearnError, match="moves 2 joints"):
        named_trajectory("ch4", panda, None, 1e-3)
    assert named_trajectory("default", panda, None, 1e-3).dof == panda.dof


def _grid_case(kind):
    t = np.linspace(0, 1, 11)
    q = np.zeros((11, 2))
    if kind == "decreasing":
        return t[::-1].copy(), q, "must increase"
    if kind == "non_uniform":
        return t**2, q, "must be uniform"
    if kind == "offset":
        return t + 0.5, q, "must start at 0 s"
    if kind == "nan_in_t":
        bad = t.copy()
        bad[4] = np.nan
        return bad, q, r"t has NaN or inf values \(first at index \(4,\)\)"
    if kind == "one_sample":
        return t[:1], q[:1], "one entry per sample"
    if kind == "mismatched_t":
        return t[:-2], q, "one entry per sample"
    if kind == "q_one_dimensional":
        return t, q[:, 0], "must all be"
    raise AssertionError(kind)


@pytest.mark.parametrize(
    "kind",
    [
        "decreasing",
        "non_uniform",
        "offset",
        "nan_in_t",
        "one_sample",
        "mismatched_t",
        "q_one_dimensional",
    ],
)
def test_trajectory_refuses_a_bad_grid_or_shape_in_one_line(kind):
    t, q, says = _grid_case(kind)
    with pytest.raises(ReplearnError, match=says) as info:
        Trajectory(t, q, np.zeros_like(q), np.zeros_like(q), name="bad")
    message = str(info.value)
    assert "\n" not in message and message.startswith("trajectory 'bad': ")


def test_trajectory_from_plain_lists_is_converted_to_float_arrays():
    traj = Trajectory([0, 1, 2], [[0, 1], [1, 2], [2, 3]], [[0, 0]] * 3, [[0, 0]] * 3)
    for arr in (traj.t, traj.q, traj.v, traj.a):
        assert isinstance(arr, np.ndarray) and arr.dtype == float
    assert (traj.dt, traj.steps, traj.dof, traj.duration) == (1.0, 2, 2, 2.0)


def test_trajectory_of_ragged_lists_is_refused():
    with pytest.raises(ReplearnError, match="q is not an array of numbers"):
        Trajectory([0.0, 1.0], [[0.0, 1.0], [1.0]], [[0.0, 0.0]] * 2, [[0.0, 0.0]] * 2)


def test_linspace_grid_is_uniform_enough():
    t = np.linspace(0, 2, 2001)  # steps differ by rounding only
    q = np.zeros((2001, 1))
    assert Trajectory(t, q, q, q).steps == 2000
