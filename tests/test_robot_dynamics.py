"""The dynamics of a loaded robot: the thesis arm's closed form, and properties on many arms.

Every check runs at seeded random states. Tolerances:

- closed form (docs/cases.md, (8.9)/(9.17)): 1e-10 absolute (the terms are of order 1 to 10);
- identities that Pinocchio computes exactly (Y theta = RNEA, ABA(RNEA(a)) = a, symmetry):
  1e-9 relative to the size of the terms;
- finite differences (central, step h = 1e-6 along a motion): 1e-7 relative to the size of
  the terms (the truncation error is O(h^2) ~ 1e-12, the rounding error eps / h ~ 1e-10).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from replearn.model.loading import load_robot
from replearn.model.planar_arm import THESIS_ARMS
from replearn.model.robot import Robot

G = 9.81
H = 1e-6  # finite-difference step, rad (or m)
FD_RTOL = 1e-7
EXACT_RTOL = 1e-9
STATES = 3  # seeded random states per robot

ARMS = [
    "panda",
    "ur5",
    "ur10",
    "xarm7",
    "kinova",  # continuous joints: nq != nv
    "z1",
    "talos_arm",
    "so101",  # example-robot-data gives it a floating root; ours is fixed to the world
    "double_pendulum",
    "double_pendulum_continuous",  # continuous joints only
    "so100",  # a joint and a link share the name "gripper"
    *THESIS_ARMS,
]

_loaded: dict[str, Robot] = {}


def robot(name: str) -> Robot:
    if name not in _loaded:
        _loaded[name] = load_robot(name)
    return _loaded[name]


def random_states(r: Robot, seed: int, n: int = STATES):
    """(q, v, a) drawn inside the joint limits (within +-pi where a joint has none)."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(r.limits.lower), r.limits.lower, -np.pi)
    hi = np.where(np.isfinite(r.limits.upper), r.limits.upper, np.pi)
    lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
    for _ in range(n):
        # Keep a margin from the limits so that q +- h stays inside them.
        q = rng.uniform(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo))
        yield q, rng.uniform(-2.0, 2.0, r.dof), rng.uniform(-3.0, 3.0, r.dof)


def close(actual, expected, rtol, what):
    """Assert equality up to rtol times the size of the expected value (at least 1)."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    scale = max(1.0, float(np.max(np.abs(expected))))
    err = float(np.max(np.abs(actual - expected)))
    assert err <= rtol * scale, f"{what}: error {err:.3g} > {rtol:.0e} x {scale:.3g}"


# -- the thesis two-link arm: closed form (8.9)/(9.17) of docs/cases.md ----------------------------


def closed_form(m1: float, m2: float, l: float, q, v):  # noqa: E741 (the thesis's l)
    """M, C q', g of an equal-length two-link arm of uniform rods (docs/cases.md)."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M = np.array(
        [
            [m1 * l**2 / 3 + m2 * l**2 * (4 / 3 + c2), m2 * l**2 * (1 / 3 + c2 / 2)],
            [m2 * l**2 * (1 / 3 + c2 / 2), m2 * l**2 / 3],
        ]
    )
    h = np.array(
        [
            -m2 * l**2 * s2 * (v[0] * v[1] + v[1] ** 2 / 2),
            m2 * l**2 * s2 * v[0] ** 2 / 2,
        ]
    )
    g = np.array(
        [
            (m1 / 2 + m2) * G * l * np.cos(q[0]) + m2 * G * l * np.cos(q[0] + q[1]) / 2,
            m2 * G * l * np.cos(q[0] + q[1]) / 2,
        ]
    )
    return M, h, g


@pytest.mark.parametrize("name", ["two_link_ch8", "two_link_ch4", "two_link_ch8_nominal"])
def test_two_link_matches_closed_form(name):
    r = robot(name)
    spec = THESIS_ARMS[name]
    (m1, m2), (l1, l2) = spec.masses, spec.lengths
    assert l1 == l2
    rng = np.random.default_rng(8)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 2)
        v = rng.uniform(-3.0, 3.0, 2)
        a = rng.uniform(-5.0, 5.0, 2)
        M, h, g = closed_form(m1, m2, l1, q, v)
        np.testing.assert_allclose(r.mass_matrix(q), M, rtol=0, atol=1e-10)
        np.testing.assert_allclose(r.coriolis_matrix(q, v) @ v, h, rtol=0, atol=1e-10)
        np.testing.assert_allclose(r.gravity(q), g, rtol=0, atol=1e-10)
        np.testing.assert_allclose(r.nonlinear_effects(q, v), h + g, rtol=0, atol=1e-10)
        np.testing.assert_allclose(r.inverse_dynamics(q, v, a), M @ a + h + g, atol=1e-10)


def test_two_link_tip_is_where_the_angles_say():
    """Angles from the horizontal in the world x-z plane: tip = l (cos q1 + cos(q1+q2), ...)."""
    r = robot("two_link_ch8")
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 2)
        x = 0.6 * (np.cos(q[0]) + np.cos(q[0] + q[1]))
        z = 0.6 * (np.sin(q[0]) + np.sin(q[0] + q[1]))
        np.testing.assert_allclose(r.frame_position(q), [x, 0.0, z], atol=1e-12)


# -- properties on every arm ---------------------------------------------------------------


@pytest.mark.parametrize("name", ARMS)
def test_configuration_is_pinocchio_integrate_from_neutral(name):
    """Our coordinates map to Pinocchio's as integrate(neutral, q) (cos, sin for continuous)."""
    r = robot(name)
    for q, _, _ in random_states(r, seed=0):
        expected = pin.integrate(r.model, pin.neutral(r.model), q)
        np.testing.assert_allclose(r.configuration(q), expected, atol=1e-14)


@pytest.mark.parametrize("name", ARMS)
def test_mass_matrix_is_symmetric_positive_definite(name):
    r = robot(name)
    for q, _, _ in random_states(r, seed=1):
        M = r.mass_matrix(q)
        assert M.shape == (r.dof, r.dof)
        np.testing.assert_array_equal(M, M.T)
        eig = np.linalg.eigvalsh(M)
        assert eig[0] > 1e-10 * eig[-1], f"{name}: eigenvalues {eig}"
        # M agrees with RNEA: column j is tau(q, 0, e_j) - g(q).
        g = r.gravity(q)
        cols = np.column_stack(
            [r.inverse_dynamics(q, np.zeros(r.dof), e) - g for e in np.eye(r.dof)]
        )
        close(M, cols, EXACT_RTOL, f"{name} M vs RNEA")


@pytest.mark.parametrize("name", ARMS)
def test_mass_matrix_derivative_minus_twice_coriolis_is_skew(name):
    """Property 2 of the thesis: M' - 2C is skew-symmetric, M' by central differences."""
    r = robot(name)
    for q, v, _ in random_states(r, seed=2):
        M_dot = (r.mass_matrix(q + H * v) - r.mass_matrix(q - H * v)) / (2 * H)
        C = r.coriolis_matrix(q, v)
        N = M_dot - 2 * C
        scale = max(1.0, float(np.max(np.abs(M_dot))), float(np.max(np.abs(C))))
        err = float(np.max(np.abs(N + N.T)))
        assert err <= FD_RTOL * scale, f"{name}: |N + N^T| = {err:.3g}"
        # And C is the Coriolis matrix of the dynamics: C v + g = RNEA(q, v, 0).
        close(C @ v + r.gravity(q), r.nonlinear_effects(q, v), EXACT_RTOL, f"{name} C v + g")


@pytest.mark.parametrize("name", ARMS)
def test_regressor_times_parameters_is_rnea(name):
    r = robot(name)
    theta = r.parameters
    assert theta.shape == (10 * r.dof,)
    for q, v, a in random_states(r, seed=3):
        Y = r.regressor(q, v, a)
        assert Y.shape == (r.dof, theta.size)
        close(Y @ theta, r.inverse_dynamics(q, v, a), EXACT_RTOL, f"{name} Y theta")


@pytest.mark.parametrize("name", ARMS)
def test_forward_dynamics_inverts_inverse_dynamics(name):
    r = robot(name)
    for q, v, a in random_states(r, seed=4):
        u = r.inverse_dynamics(q, v, a)
        close(r.forward_dynamics(q, v, u), a, EXACT_RTOL, f"{name} ABA(RNEA(a))")


@pytest.mark.parametrize("name", ARMS)
def test_frame_jacobian_matches_finite_differences(name):
    r = robot(name)
    for q, _, _ in random_states(r, seed=5):
        J = r.frame_jacobian(q)
        assert J.shape == (6, r.dof)
        J_fd = np.zeros((6, r.dof))
        for j, e in enumerate(np.eye(r.dof)):
            J_fd[:3, j] = (r.frame_position(q + H * e) - r.frame_position(q - H * e)) / (2 * H)
            # World angular velocity: R(q + h e) R(q - h e)^T = exp(2 h [w]).
            R_rel = r.frame_rotation(q + H * e) @ r.frame_rotation(q - H * e).T
            J_fd[3:, j] = pin.log3(R_rel) / (2 * H)
        close(J, J_fd, FD_RTOL, f"{name} frame Jacobian")


@pytest.mark.parametrize("name", ARMS)
def test_frame_drift_matches_finite_differences(name):
    """J' v = d/dt [J(q + t v) v] at t = 0, by central differences."""
    r = robot(name)
    for q, v, _ in random_states(r, seed=6):
        drift = r.frame_drift(q, v)
        assert drift.shape == (6,)
        fd = (r.frame_jacobian(q + H * v) @ v - r.frame_jacobian(q - H * v) @ v) / (2 * H)
        close(drift, fd, FD_RTOL, f"{name} drift")


@pytest.mark.parametrize("name", ["panda", "kinova", "two_link_ch8"])
def test_named_frame_jacobian_and_drift(name):
    """The same checks for a frame other than the end effector."""
    r = robot(name)
    frame = r.model.frames[r.model.nframes // 2].name
    for q, v, _ in random_states(r, seed=7, n=2):
        J = r.frame_jacobian(q, frame)
        dp = (r.frame_position(q + H * v, frame) - r.frame_position(q - H * v, frame)) / (2 * H)
        close(J[:3] @ v, dp, FD_RTOL, f"{name} {frame} J v")
        fd = (r.frame_jacobian(q + H * v, frame) @ v - r.frame_jacobian(q - H * v, frame) @ v) / (
            2 * H
        )
        close(r.frame_drift(q, v, frame), fd, FD_RTOL, f"{name} {frame} drift")


def test_unknown_frame_is_refused():
    from replearn.errors import ReplearnError

    r = robot("two_link_ch8")
    with pytest.raises(ReplearnError, match="no frame named 'nowhere'"):
        r.frame_jacobian(np.zeros(2), "nowhere")


@pytest.mark.parametrize("name", ARMS)
def test_limits_and_reference(name):
    """Limits have one entry per dof, lower < upper, and the reference posture is inside."""
    r = robot(name)
    lim = r.limits
    for arr in (lim.lower, lim.upper, lim.velocity, lim.effort):
        assert arr.shape == (r.dof,)
    assert np.all(lim.lower < lim.upper)
    assert np.all(lim.velocity > 0) and np.all(lim.effort > 0)
    assert r.reference.shape == (r.dof,)
    assert np.all((r.reference >= lim.lower) & (r.reference <= lim.upper))


@pytest.mark.parametrize("name", ["two_link_ch8", "kinova"])
def test_coordinates_of_the_wrong_length_are_refused(name):
    from replearn.errors import ReplearnError

    r = robot(name)
    q = np.full(r.dof, 0.3)
    np.testing.assert_array_equal(r.mass_matrix(list(q)), r.mass_matrix(q))  # lists do too
    with pytest.raises(ReplearnError, match=f"one value per degree of freedom \\({r.dof}"):
        r.gravity(np.zeros(r.dof + 1))
    with pytest.raises(ReplearnError, match="got shape"):
        r.frame_position(np.zeros(r.model.nq + 1))
