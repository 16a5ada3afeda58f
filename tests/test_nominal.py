"""The nominal model a controller believes in: scaled inertias, a payload, other lengths.

Tolerances: 1e-12 absolute for Pinocchio against Pinocchio or a closed form (terms of order 1
to 100); masses compared exactly where the arithmetic is exact.
"""

from __future__ import annotations

import numpy as np
import pytest

from replearn.errors import ReplearnError
from replearn.model.loading import load_robot
from replearn.model.planar_arm import planar_arm

G = 9.81
ROBOTS = ["two_link_ch8", "panda", "ur5", "kinova"]


def states(r, seed, n=3):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-2, 2, r.dof), rng.uniform(-2, 2, r.dof), rng.uniform(-3, 3, r.dof)


def total_mass(r):
    return sum(inertia.mass for inertia in r.model.inertias[1:])


@pytest.mark.parametrize("name", ROBOTS)
def test_zero_error_gives_the_same_dynamics(name):
    r = load_robot(name)
    n = r.nominal(0.0)
    assert n is not r and n.model is not r.model
    assert (n.name, n.dof, n.ee_frame) == (r.name, r.dof, r.ee_frame)
    np.testing.assert_array_equal(n.parameters, r.parameters)
    for q, v, a in states(r, seed=0):
        np.testing.assert_allclose(n.inverse_dynamics(q, v, a), r.inverse_dynamics(q, v, a))
        np.testing.assert_allclose(n.mass_matrix(q), r.mass_matrix(q))


@pytest.mark.parametrize("name", ROBOTS)
def test_model_error_spreads_over_the_bodies(name):
    """Error 0.2: every body's mass off by 10-20 %, both signs, inertia scaled alike."""
    r = load_robot(name)
    n = r.nominal(0.2)
    assert n.name != r.name and "0.2" in n.name
    factors = []
    for true, model in zip(r.model.inertias[1:], n.model.inertias[1:], strict=True):
        if true.mass == 0.0:
            continue
        f = model.mass / true.mass
        factors.append(f)
        assert 0.1 - 1e-12 <= abs(f - 1) <= 0.2 + 1e-12, f"{name}: mass factor {f}"
        np.testing.assert_allclose(model.lever, true.lever, atol=1e-15)  # centre stays
        np.testing.assert_allclose(model.inertia, f * true.inertia, rtol=1e-12, atol=1e-15)
    factors = np.array(factors)
    assert np.any(factors > 1) and np.any(factors < 1), f"{name}: one sign only {factors}"
    assert len(set(np.round(factors, 12))) > 1 or len(factors) == 1
    q, v, a = next(states(r, seed=1))
    assert not np.allclose(n.inverse_dynamics(q, v, a), r.inverse_dynamics(q, v, a))


@pytest.mark.parametrize("name", ROBOTS)
def test_model_error_is_deterministic(name):
    r = load_robot(name)
    first, second = r.nominal(0.2), r.nominal(0.2)
    np.testing.assert_array_equal(first.parameters, second.parameters)
    # ...and does not depend on the robot object it was made from.
    np.testing.assert_array_equal(load_robot(name).nominal(0.2).parameters, first.parameters)


@pytest.mark.parametrize("error", [1.0, -0.1, float("nan")])
def test_model_error_out_of_range(error):
    with pytest.raises(ReplearnError, match="model_error must be in"):
        load_robot("two_link_ch8").nominal(error)


@pytest.mark.parametrize("name", ROBOTS)
def test_payload_adds_that_mass_at_the_end_effector(name):
    r = load_robot(name)
    payload = 0.7
    n = r.nominal(0.0, payload=payload)
    assert total_mass(n) == pytest.approx(total_mass(r) + payload, abs=1e-12)
    assert n.dof == r.dof and n.ee_frame == r.ee_frame
    # The extra gravity torque is that of a point-like load at the end-effector frame.
    for q, _, _ in states(r, seed=2):
        J = r.frame_jacobian(q)[:3]
        extra = J.T @ np.array([0.0, 0.0, payload * G])
        np.testing.assert_allclose(n.gravity(q) - r.gravity(q), extra, atol=1e-12)
    # Model error and payload together: the payload comes on top of the scaled bodies.
    both = r.nominal(0.2, payload=payload)
    assert total_mass(both) == pytest.approx(total_mass(r.nominal(0.2)) + payload, abs=1e-12)


def test_removing_a_payload_restores_the_robot():
    r = load_robot("ur5")
    back = r.with_payload(1.2).with_payload(-1.2)
    assert total_mass(back) == pytest.approx(total_mass(r), abs=1e-12)
    for q, v, a in states(r, seed=3):
        np.testing.assert_allclose(
            back.inverse_dynamics(q, v, a), r.inverse_dynamics(q, v, a), atol=1e-10
        )
    lighter = r.with_payload(1.2).with_payload(-0.5)
    assert total_mass(lighter) == pytest.approx(total_mass(r) + 0.7, abs=1e-12)


def test_removing_more_than_the_last_body_has_is_refused():
    r = load_robot("two_link_ch8")
    with pytest.raises(ReplearnError, match="smaller payload"):
        r.with_payload(-3.0)  # the last link has 2.5 kg


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_payload_must_be_finite(bad):
    with pytest.raises(ReplearnError, match="payload"):
        load_robot("two_link_ch8").nominal(0.0, payload=bad)


def _two_link_closed_form(m1, m2, l, q, v):  # noqa: E741 (the thesis's l)
    """M, C q', g of docs/cases.md's equal-length two-link arm of rods."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M = l**2 * np.array(
        [[m1 / 3 + m2 * (4 / 3 + c2), m2 * (1 / 3 + c2 / 2)], [m2 * (1 / 3 + c2 / 2), m2 / 3]]
    )
    h = m2 * l**2 * s2 * np.array([-(v[0] * v[1] + v[1] ** 2 / 2), v[0] ** 2 / 2])
    g2 = m2 * G * l * np.cos(q[0] + q[1]) / 2
    g = np.array([(m1 / 2 + m2) * G * l * np.cos(q[0]) + g2, g2])
    return M, h, g


@pytest.mark.parametrize(
    "make",
    [lambda: load_robot("two_link_ch8_nominal"), lambda: planar_arm((1.7, 3.1), (0.8, 0.8))],
    ids=["shipped", "generated"],
)
def test_planar_nominal_with_other_lengths(make):
    """Ch. 8's model: m1 = 1.7, m2 = 3.1 kg and l = 0.8 m, where the true arm has 0.6 m."""
    n, true = make(), load_robot("two_link_ch8")
    np.testing.assert_allclose(n.frame_position(np.zeros(2)), [1.6, 0, 0], atol=1e-12)
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, v = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        M, h, g = _two_link_closed_form(1.7, 3.1, 0.8, q, v)
        np.testing.assert_allclose(n.mass_matrix(q), M, rtol=0, atol=1e-10)
        np.testing.assert_allclose(n.coriolis_matrix(q, v) @ v, h, rtol=0, atol=1e-10)
        np.testing.assert_allclose(n.gravity(q), g, rtol=0, atol=1e-10)
        assert not np.allclose(n.mass_matrix(q), true.mass_matrix(q))
