"""The trial model G against whole simulated trials, and G^T as its adjoint."""

import numpy as np
import pytest

from replearn import load_robot
from replearn.analysis.jacobians import midpoint_step_jacobians, step_jacobians
from replearn.analysis.trial_model import (
    closed_loop,
    fd_step_jacobian,
    simulate_reference,
    step_jacobian,
    trial_model,
)
from replearn.controllers.base import Controller, Task
from replearn.motion.trajectory import default_motion
from replearn.plants import RigidPlant
from replearn.plants.flexible import FlexiblePlant
from replearn.plants.friction import FrictionPlant
from replearn.runs.simulate import TrialSettings, run_trial


class Fixed(Controller):
    """A fixed feedforward plus the loop's feedback."""

    name = ""
    summary = ""

    def __init__(self, loop, ff):
        self.loop, self.ff = loop, ff

    def command(self, i, y):
        return self.loop.feedback(i, y), self.ff[i]


def _smooth(rng, shape, scale, width=30):
    x = rng.standard_normal(shape)
    kernel = np.exp(-0.5 * (np.arange(-3 * width, 3 * width + 1) / width) ** 2)
    kernel /= kernel.sum()
    return np.stack([np.convolve(x[:, j], kernel, "same") for j in range(shape[1])], 1) * scale


def _setup(name, flexible=False, duration=1.0):
    robot = load_robot(name)
    tr = default_motion(robot, duration=duration)
    plant = FlexiblePlant(robot, 1e4, 0.1) if flexible else RigidPlant(robot)
    task = Task(tr, robot, plant.spec)
    return plant, tr, task, closed_loop(task)


@pytest.mark.parametrize(
    "name, flexible",
    [
        ("two_link_ch4", False),
        ("panda", False),
        ("panda", True),
        ("ur5", False),
        ("kinova", False),  # continuous joints: Pinocchio's q is (cos, sin), ours the angle
    ],
)
def test_G_matches_finite_differences_of_simulated_trials(name, flexible):
    plant, tr, task, loop = _setup(name, flexible)
    settings = TrialSettings(saturate=False)
    base_law = Fixed(loop, loop.u_ref)
    base_law.reset(task)
    base = run_trial(plant, base_law, tr, settings=settings)
    G = trial_model(loop, tr, along=base)  # along the trial, as the laws use it
    rng = np.random.default_rng(0)
    du = _smooth(rng, loop.u_ref.shape, 0.02 * np.abs(loop.u_ref).max(axis=0) + 0.01)
    errors = []
    for eps in (1.0, 0.25):
        law = Fixed(loop, loop.u_ref + eps * du)
        law.reset(task)
        dy = (run_trial(plant, law, tr, settings=settings).q - base.q)[1:] / eps
        errors.append(np.linalg.norm(dy - G.apply(du)) / np.linalg.norm(dy))
    print(name, flexible, "relative error of G du:", errors)
    # the difference quotient itself is O(eps) off the derivative: 1e-3 at this size
    assert errors[-1] < 2e-3
    assert errors[-1] < errors[0]  # and it shrinks with eps: first order


@pytest.mark.parametrize("name, flexible", [("two_link_ch4", False), ("panda", True)])
def test_adjoint_is_the_transpose(name, flexible):
    _, tr, _, loop = _setup(name, flexible, duration=0.3)
    G = trial_model(loop, tr)
    rng = np.random.default_rng(1)
    x = rng.standard_normal((G.steps, G.dof))
    y = rng.standard_normal((G.steps, G.dof))
    lhs, rhs = np.sum(G.apply(x) * y), np.sum(x * G.adjoint(y))
    assert abs(lhs - rhs) <= 1e-10 * max(abs(lhs), 1e-30) * G.steps
    f, g = np.sum(G.feedback_change(x) * y), np.sum(x * G.feedback_adjoint(y))
    assert abs(f - g) <= 1e-10 * max(abs(f), 1e-30) * G.steps


@pytest.mark.parametrize("name", ["panda", "kinova"])
def test_analytic_step_jacobian_matches_finite_differences(name):
    robot = load_robot(name)
    rng = np.random.default_rng(2)
    q = robot.reference + 0.3 * rng.standard_normal(robot.dof)
    x = np.concatenate([q, rng.standard_normal(robot.dof)])
    u = robot.gravity(q) + rng.standard_normal(robot.dof)
    for plant, state in (
        (RigidPlant(robot), x),
        (
            FlexiblePlant(robot, 1e4, 0.1),
            np.concatenate([x[: robot.dof], q + 1e-3, x[robot.dof :], x[robot.dof :]]),
        ),
        # joint friction, smoothed over 0.05 rad/s so that the step is smooth at these rates
        (FrictionPlant(robot, np.full(robot.dof, 0.5), np.full(robot.dof, 0.8), 0.05), x),
    ):
        A, B = step_jacobian(plant, state, u, 1e-3)
        Af, Bf = fd_step_jacobian(plant, state, u, 1e-3)
        assert np.allclose(A, Af, atol=1e-6), np.abs(A - Af).max()
        assert np.allclose(B, Bf, atol=1e-8 + 1e-5 * np.abs(B).max()), np.abs(B - Bf).max()


@pytest.mark.parametrize("method", ["rk4", "euler"])
@pytest.mark.parametrize("name", ["two_link_ch4", "kinova"])
def test_batched_step_jacobians_are_the_per_sample_ones(name, method):
    # step_jacobians runs Pinocchio stage by stage over all samples and batches the chain
    # rule: the same Jacobians as step_jacobian sample by sample, to rounding (ABA's rate
    # from computeABADerivatives, not aba: 1e-13 apart, which the friction's tanh enlarges)
    robot = load_robot(name)
    n, rng = robot.dof, np.random.default_rng(3)
    q = robot.reference + 0.3 * rng.standard_normal((5, n))
    v = rng.standard_normal((5, n))
    u = np.stack([robot.gravity(qi) for qi in q]) + rng.standard_normal((5, n))
    for plant, states in (
        (RigidPlant(robot), np.hstack([q, v])),
        (FlexiblePlant(robot, 1e4, 0.1, 0.01), np.hstack([q, q + 1e-3, v, 0.9 * v])),
        (FrictionPlant(robot, np.full(n, 0.5), np.full(n, 0.8), 0.05), np.hstack([q, v])),
    ):
        A, B = step_jacobians(plant, states, u, 1e-3, method)
        for i in range(5):
            Ai, Bi = step_jacobian(plant, states[i], u[i], 1e-3, method)
            assert np.allclose(A[i], Ai, rtol=0, atol=1e-10 * np.abs(Ai).max()), type(plant)
            assert np.allclose(B[i], Bi, rtol=0, atol=1e-10 * np.abs(Bi).max()), type(plant)


@pytest.mark.parametrize("name", ["two_link_ch4", "kinova"])
def test_midpoint_jacobians_are_the_rk4_stages_ones_along_a_trial(name):
    # one Pinocchio call a step, at its middle, against the four of the RK4 stages along a
    # simulated 1 s trial of the rigid model under its PD: within 1e-5 of A - I and of B
    plant, tr, task, loop = _setup(name)
    X, U = simulate_reference(plant, tr, 1.05 * loop.u_ref, loop.K, loop.x_ref)
    A, B = step_jacobians(plant, X[:-1], U, tr.dt)
    Am, Bm = midpoint_step_jacobians(plant, X, U, tr.dt)
    change_A = np.abs(Am - A).max() / np.abs(A - np.eye(A.shape[1])).max()
    change_B = np.abs(Bm - B).max() / np.abs(B).max()
    print(f"{name}: midpoint against stages, A {change_A:.1e}, B {change_B:.1e}")
    assert change_A < 1e-5 and change_B < 1e-5
