"""One trial: integrator order, start state, held commands, saturation, noise, divergence."""

import re

import numpy as np
import pinocchio as pin
import pytest

from replearn import DivergenceError, MeasurementNoise, ReplearnError, TrialSettings, load_robot
from replearn.controllers.base import Controller, Task
from replearn.controllers.pd import PD
from replearn.motion.trajectory import polynomial, thesis_trajectory
from replearn.plants.base import Measurement, Plant
from replearn.plants.rigid import RigidPlant
from replearn.runs.loop import learn
from replearn.runs.simulate import run_trial


@pytest.fixture(scope="module")
def two_link():
    return load_robot("two_link_ch4")


class Commands(Controller):
    """A fixed command sequence u[i] (as feedforward) that records what it was shown."""

    name = ""  # not a registered law
    summary = "test double"

    def __init__(self, u):
        self.u = np.atleast_2d(np.asarray(u, float))
        self.seen = []

    def command(self, i, y):
        self.seen.append((i, y.q.copy(), y.v.copy()))
        u = self.u[min(i, len(self.u) - 1)]
        return np.zeros_like(u), u


class PositiveFeedback(Controller):
    """U = +k (q - q_d) on one joint from trial ``from_trial`` on: a law that must blow up."""

    name = ""
    summary = "test double"

    def __init__(self, k, joint, from_trial=1):
        self.k, self.joint, self.from_trial = k, joint, from_trial

    def start_trial(self, index):
        self.on = index >= self.from_trial

    def command(self, i, y):
        u = np.zeros_like(y.q)
        if self.on:
            u[self.joint] = self.k * (y.q - self.task.trajectory.q[i])[self.joint]
        return u, np.zeros_like(u)


class DoubleIntegrator(Plant):
    """Q'' = u around a robot (for its dof, limits and joint names): exact answers to compare."""

    def __init__(self, robot):
        self.robot = robot

    def initial_state(self, q0, v0, a0=None):
        return np.concatenate([q0, v0]).astype(float)

    def derivative(self, x, u):
        return np.concatenate([x[self.dof :], u])

    def measure(self, x, u):
        n = self.dof
        return Measurement(x[:n].copy(), x[n:].copy())

    def with_robot(self, robot):
        return DoubleIntegrator(robot)


def rest(robot, duration, dt=1e-3, q0=None):
    """A motion that stays at q0 (the robot's reference by default)."""
    q0 = robot.reference if q0 is None else q0
    return polynomial([[c] for c in q0], duration, dt, "rest")


# -- integrators --------------------------------------------------------------------------


def final_state(plant, dt, integrator, duration=0.5):
    traj = polynomial([[0.3, 0.5], [-0.2, 1.0]], duration, dt)  # starts at q = (0.3, -0.2)
    settings = TrialSettings(integrator=integrator, saturate=False)
    trial = run_trial(plant, Commands([5.0, -2.0]), traj, 1, settings)
    return np.concatenate([trial.q[-1], trial.v[-1]])


@pytest.mark.parametrize(
    ("integrator", "dts", "order"),
    [("rk4", [0.02, 0.01, 0.005], 4), ("euler", [0.004, 0.002, 0.001], 1)],
)
def test_integrator_order(two_link, integrator, dts, order):
    """Halving dt divides the error by 2^order against a fine RK4 reference."""
    plant = RigidPlant(two_link)
    reference = final_state(plant, 1e-4, "rk4")
    errors = [np.abs(final_state(plant, dt, integrator) - reference).max() for dt in dts]
    observed = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(observed - order) < 0.3), f"{integrator}: errors {errors}"


def test_unknown_integrator():
    with pytest.raises(ReplearnError, match="unknown integrator"):
        TrialSettings(integrator="rk45")


# -- start state and the held command -----------------------------------------------------


def test_starts_at_the_desired_initial_state(two_link):
    traj = thesis_trajectory("ch4", duration=0.05)  # q_d'(0) = (pi, 0): a moving start
    trial = run_trial(RigidPlant(two_link), Commands([0.0, 0.0]), traj)
    np.testing.assert_array_equal(trial.q[0], traj.q[0])
    np.testing.assert_array_equal(trial.v[0], traj.v[0])
    assert np.all(trial.error[0] == 0.0)


@pytest.mark.parametrize("initial_error", [0.05, (0.1, -0.2)])
def test_initial_error_is_added_to_the_start(two_link, initial_error):
    traj = thesis_trajectory("ch4", duration=0.05)
    settings = TrialSettings(initial_error=initial_error)
    trial = run_trial(RigidPlant(two_link), Commands([0.0, 0.0]), traj, 1, settings)
    np.testing.assert_allclose(trial.q[0], traj.q[0] + np.asarray(initial_error), atol=1e-15)
    np.testing.assert_array_equal(trial.v[0], traj.v[0])


def test_bad_initial_error(two_link):
    traj = thesis_trajectory("ch4", duration=0.05)
    with pytest.raises(ReplearnError, match="one value per joint"):
        run_trial(
            RigidPlant(two_link), Commands([0, 0]), traj, 1, TrialSettings(initial_error=(0.1,) * 3)
        )
    with pytest.raises(ReplearnError, match="finite"):
        TrialSettings(initial_error=float("nan"))


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_command_is_held_over_each_step(two_link, integrator):
    """On q'' = u a piecewise-constant u has a closed-form answer; any other hold misses it."""
    dt, n = 0.01, two_link.dof
    traj = rest(two_link, 0.3, dt, q0=np.array([0.2, -0.1]))
    rng = np.random.default_rng(1)
    u = rng.uniform(-3.0, 3.0, (traj.steps, n))
    law = Commands(u)
    trial = run_trial(DoubleIntegrator(two_link), law, traj, 1, TrialSettings(integrator))
    q, v = np.empty((traj.steps + 1, n)), np.empty((traj.steps + 1, n))
    q[0], v[0] = traj.q[0], traj.v[0]
    for i in range(traj.steps):
        v[i + 1] = v[i] + dt * u[i]
        if integrator == "rk4":  # exact for a constant acceleration
            q[i + 1] = q[i] + dt * v[i] + 0.5 * dt**2 * u[i]
        else:  # symplectic Euler: positions with the new velocities
            q[i + 1] = q[i] + dt * v[i + 1]
    np.testing.assert_allclose(trial.v, v, atol=1e-12)
    np.testing.assert_allclose(trial.q, q, atol=1e-12)
    np.testing.assert_array_equal(trial.u, u)
    # One command per step, computed from what the sensors read at t_i.
    assert [i for i, _, _ in law.seen] == list(range(traj.steps))
    for i, qi, vi in law.seen:
        np.testing.assert_array_equal(qi, trial.q_measured[i])
        np.testing.assert_array_equal(vi, trial.v_measured[i])
    assert trial.q.shape == (traj.steps + 1, n) and trial.u.shape == (traj.steps, n)


# -- saturation -----------------------------------------------------------------------------


def test_saturation_clips_at_the_urdf_effort_and_counts(panda):
    dt, k = 1e-3, 50
    effort = panda.limits.effort
    np.testing.assert_array_equal(effort, panda.model.effortLimit)  # Panda: 87 and 12 N m
    traj = rest(panda, 0.1, dt)
    u = np.full((traj.steps, panda.dof), 100.0)
    u[k:] = 0.5 * effort  # inside the limits from step k on
    u[:k, 2] = -100.0
    trial = run_trial(DoubleIntegrator(panda), Commands(u), traj)
    assert trial.saturated_steps == k
    assert trial.metrics()["saturated_steps"] == k
    np.testing.assert_array_equal(trial.u, np.clip(u, -effort, effort))
    np.testing.assert_array_equal(trial.u_feedforward, u)  # the law's own, before clipping
    # The plant got the clipped torque: q'' = u for the double integrator.
    np.testing.assert_allclose(trial.v[k], k * dt * np.clip(u[0], -effort, effort), rtol=1e-12)


def test_saturation_off(panda):
    dt = 1e-3
    traj = rest(panda, 0.05, dt)
    u = np.full((traj.steps, panda.dof), 100.0)
    trial = run_trial(DoubleIntegrator(panda), Commands(u), traj, 1, TrialSettings(saturate=False))
    assert trial.saturated_steps == 0
    np.testing.assert_array_equal(trial.u, u)
    np.testing.assert_allclose(trial.v[-1], traj.steps * dt * 100.0, rtol=1e-12)


def test_no_saturation_where_the_urdf_gives_no_effort(two_link):
    model = pin.Model(two_link.model)
    model.effortLimit[:] = 0.0  # Pinocchio's "no limit"
    unlimited = two_link.copy_with(model, "unlimited")
    assert not unlimited.limits.has_effort
    traj = rest(unlimited, 0.05)
    trial = run_trial(DoubleIntegrator(unlimited), Commands([1e4, -1e4]), traj)
    assert trial.saturated_steps == 0
    assert np.all(trial.u == [1e4, -1e4])


# -- measurement noise -----------------------------------------------------------------------


def noisy_trial(robot, seed, noise=None, duration=2.0):
    traj = thesis_trajectory("ch4", duration=duration)
    law = PD()
    law.reset(Task(traj, robot))
    settings = TrialSettings(noise=noise or MeasurementNoise())
    return run_trial(RigidPlant(robot), law, traj, 1, settings, np.random.default_rng(seed)), traj


def test_noise_is_zero_mean_white_with_the_documented_relative_std(two_link):
    trial, traj = noisy_trial(two_link, seed=7)
    samples = traj.steps + 1
    for measured, true, desired, fraction in (
        (trial.q_measured, trial.q, traj.q, 0.05),
        (trial.v_measured, trial.v, traj.v, 0.10),
    ):
        noise = measured - true
        sigma = fraction * np.sqrt(np.mean(desired**2, axis=0))  # of MeasurementNoise's doc
        assert np.all(np.abs(noise.mean(axis=0)) < 5 * sigma / np.sqrt(samples))
        # The sample std is within 5 of its standard errors, sigma / sqrt(2 samples).
        np.testing.assert_allclose(noise.std(axis=0), sigma, rtol=5 / np.sqrt(2 * samples))
        lag1 = [np.corrcoef(noise[1:, j], noise[:-1, j])[0, 1] for j in range(noise.shape[1])]
        assert np.all(np.abs(lag1) < 5 / np.sqrt(samples)), f"noise is not white: {lag1}"


def test_noise_on_the_measurement_only(two_link):
    trial, traj = noisy_trial(two_link, seed=7, duration=0.5)
    assert not np.allclose(trial.q_measured, trial.q)

    # The true state is smooth (it is integrated); the noisy one is not.
    def roughness(x):
        return np.abs(np.diff(x, 2, axis=0)).max()

    assert roughness(trial.q) < 1e-3 * roughness(trial.q_measured)
    # The figures are of the true state; the measured error is kept apart.
    np.testing.assert_array_equal(trial.error, trial.q - traj.q)
    np.testing.assert_array_equal(trial.measured_error, trial.q_measured - traj.q)
    assert trial.metrics()["rms_error"] == pytest.approx(np.sqrt(np.mean(trial.error**2)))


def test_noise_fractions_are_honoured(two_link):
    trial, _ = noisy_trial(two_link, 3, MeasurementNoise(position=0.01, velocity=0.0), 0.5)
    np.testing.assert_array_equal(trial.v_measured, trial.v)
    assert np.any(trial.q_measured != trial.q)


def test_noise_is_reproducible_from_the_seed(two_link):
    a, _ = noisy_trial(two_link, seed=11, duration=0.3)
    b, _ = noisy_trial(two_link, seed=11, duration=0.3)
    c, _ = noisy_trial(two_link, seed=12, duration=0.3)
    for key in ("q", "v", "q_measured", "v_measured", "u"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert not np.array_equal(a.q_measured, c.q_measured)


def test_no_noise_measures_the_true_state(two_link):
    traj = thesis_trajectory("ch4", duration=0.2)
    law = PD()
    law.reset(Task(traj, two_link))
    trial = run_trial(RigidPlant(two_link), law, traj)
    np.testing.assert_array_equal(trial.q_measured, trial.q)
    np.testing.assert_array_equal(trial.v_measured, trial.v)
    trial.q_measured[0] += 1.0  # separate arrays, not views of each other
    assert trial.q[0, 0] != trial.q_measured[0, 0]


@pytest.mark.parametrize("bad", [{"position": -0.1}, {"velocity": -1.0}])
def test_negative_noise(bad):
    with pytest.raises(ReplearnError, match="noise"):
        MeasurementNoise(**bad)


# -- divergence ---------------------------------------------------------------------------------


def parse_divergence(message):
    m = re.search(
        r"trial (\d+) diverged at t = ([0-9.]+) s: joint '([^']+)' (.+?) reached", message
    )
    assert m, message
    return int(m[1]), float(m[2]), m[3], m[4]


def test_positive_feedback_diverges_and_names_trial_time_joint(two_link):
    traj = rest(two_link, 2.0)
    law = PositiveFeedback(k=1e3, joint=1)
    law.reset(Task(traj, two_link))
    settings = TrialSettings(saturate=False, initial_error=(0.0, 1e-3))
    with pytest.raises(DivergenceError) as info:
        run_trial(RigidPlant(two_link), law, traj, 4, settings)
    index, t, joint, what = parse_divergence(str(info.value))
    assert index == 4
    assert joint == two_link.joint_names[1]
    assert what in ("position", "velocity")
    assert 0.01 < t < 1.0, "e grows like exp(t sqrt(k / M22)): out within the trial, not at once"
    assert isinstance(info.value, ReplearnError)


def test_divergence_in_the_learning_loop_names_the_trial(two_link):
    traj = rest(two_link, 1.0)
    law = PositiveFeedback(k=1e3, joint=0, from_trial=2)
    settings = TrialSettings(saturate=False, initial_error=(1e-3, 0.0))
    with pytest.raises(DivergenceError, match="trial 2 diverged"):
        learn(RigidPlant(two_link), law, traj, two_link, trials=3, settings=settings)


class NaNAfter(DoubleIntegrator):
    """Q'' = u until joint 1 passes 0.1, then NaN in the acceleration of one state entry."""

    def __init__(self, robot, entry, motors=False):
        super().__init__(robot)
        self.entry, self.motors = entry, motors

    def initial_state(self, q0, v0, a0=None):
        x = super().initial_state(q0, v0)
        if self.motors:  # (q, theta, q', theta') as a flexible-joint plant lays it out
            n = self.dof
            x = np.concatenate([x[:n], x[:n], x[n:], x[n:]])
        return x

    def derivative(self, x, u):
        half = x.size // 2
        out = np.concatenate([x[half:], np.zeros(half)])
        out[half : half + self.dof] = u
        if x[0] > 0.1:
            out[self.entry] = np.nan
        return out

    def measure(self, x, u):
        half = x.size // 2
        return Measurement(x[: self.dof].copy(), x[half : half + self.dof].copy())


@pytest.mark.parametrize(
    ("entry", "motors", "joint", "what"),
    [(3, False, 1, "velocity"), (2, False, 0, "velocity"), (7, True, 1, "motor velocity")],
)
def test_nan_state_names_the_joint_and_time(two_link, entry, motors, joint, what):
    dt = 1e-3
    traj = polynomial([[0.0, 1.0], [0.0, 0.0]], 0.5, dt)  # q1 = t: passes 0.1 at t = 0.1 s
    plant = NaNAfter(two_link, entry, motors)
    with pytest.raises(DivergenceError) as info:
        run_trial(plant, Commands([0.0, 0.0]), traj, 1, TrialSettings(saturate=False))
    index, t, name, kind = parse_divergence(str(info.value))
    assert (index, name, kind) == (1, two_link.joint_names[joint], what)
    assert t == pytest.approx(0.1, abs=2 * dt)
