"""The flexible-joint plant (6.1)-(6.2): equations, layout, K -> infinity, --flexible text."""

import warnings

import numpy as np
import pytest

from replearn.controllers.registry import make_controller
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.model.loading import load_robot
from replearn.motion.trajectory import default_motion
from replearn.plants.flexible import FlexiblePlant
from replearn.plants.integrators import rk4, semi_implicit_euler
from replearn.plants.rigid import RigidPlant
from replearn.runs.loop import learn
from replearn.scenarios.flexible import flexible_plant as plant_from_option
from replearn.scenarios.grammar import parse_flexible


@pytest.fixture(scope="module")
def arm():
    return load_robot("two_link_ch10")


def test_derivative_is_the_spong_model(arm):
    K, J, D = np.array([800.0, 1200.0]), np.array([0.1, 0.05]), np.array([0.3, 0.0])
    plant = FlexiblePlant(arm, K, J, D)
    rng = np.random.default_rng(1)
    q, theta, v, w, u = (rng.standard_normal(2) for _ in range(5))
    x = np.concatenate([q, theta, v, w])
    dx = plant.derivative(x, u)
    M, C, g = arm.mass_matrix(q), arm.coriolis_matrix(q, v), arm.gravity(q)
    # (6.1): M q'' + C q' + g + K (q - theta) = 0; (6.2): J theta'' - K (q - theta) = u - D w.
    assert np.allclose(dx[:2], v) and np.allclose(dx[2:4], w)
    assert np.allclose(M @ dx[4:6] + C @ v + g + K * (q - theta), 0.0, atol=1e-10)
    assert np.allclose(J * dx[6:] - K * (q - theta) + D * w, u, atol=1e-10)


def test_state_layout_and_measurement(arm):
    plant = FlexiblePlant(arm, 1000.0, 0.1)
    x = np.arange(8.0)
    y = plant.measure(x, np.zeros(2))
    assert np.array_equal(y.q, [0, 1]) and np.array_equal(y.motor_q, [2, 3])
    assert np.array_equal(y.v, [4, 5]) and np.array_equal(y.motor_v, [6, 7])
    assert plant.kind == "flexible" and plant.dof == 2
    # positions first: the semi-implicit Euler moves (q, theta) with (q', theta').
    x1 = semi_implicit_euler(plant, x, np.zeros(2), 1e-3)
    assert np.allclose(x1[:4], x[:4] + 1e-3 * x1[4:])


def test_initial_state_rests_on_the_desired_start(arm):
    plant = FlexiblePlant(arm, 1000.0, 0.1)
    q0 = np.array([0.3, -0.4])
    x0 = plant.initial_state(q0, np.zeros(2))
    assert np.allclose(x0[:2], q0)
    assert np.allclose(x0[2:4], q0 + arm.gravity(q0) / 1000.0)
    # The motor holding the spring's torque g(q0) keeps everything still.
    dx = plant.derivative(x0, arm.gravity(q0))
    assert np.allclose(dx, 0.0, atol=1e-9)


def _open_loop(plant, x0, dt, steps, torque):
    x = x0.copy()
    out = [x0[: plant.dof]]
    for i in range(steps):
        x = rk4(plant, x, torque(i * dt), dt)
        out.append(x[: plant.dof])
    return np.array(out)


def test_stiff_joints_move_like_the_rigid_robot_with_the_motor_inertia(arm):
    """As K grows the link follows the rigid arm (M + J) q'' + C q' + g = u."""
    J = np.array([0.1, 0.05])
    q0 = np.array([0.2, 0.5])
    dt, steps = 1e-4, 4000

    def torque(t):
        return arm.gravity(q0) + np.array([4.0 * np.sin(5 * t), -2.0 * np.cos(3 * t)])

    flexible = FlexiblePlant(arm, 1e3, J)
    rigid = RigidPlant(flexible.rigid_limit())
    q_rigid = _open_loop(rigid, rigid.initial_state(q0, np.zeros(2)), dt, steps, torque)
    gaps = []
    for K in (1e3, 1e4, 1e5):
        plant = FlexiblePlant(arm, K, J)
        q = _open_loop(plant, plant.initial_state(q0, np.zeros(2)), dt, steps, torque)
        gaps.append(float(np.abs(q - q_rigid).max()))
    # The gap shrinks like 1/K (2.2e-3, 2.2e-4, 2.2e-5 rad here).
    assert gaps[1] < 0.2 * gaps[0] and gaps[2] < 0.2 * gaps[1]
    assert gaps[2] < 1e-4
    # ... and not the rigid arm without the motor inertia: J really is on the diagonal.
    bare = _open_loop(RigidPlant(arm), np.concatenate([q0, np.zeros(2)]), dt, steps, torque)
    assert np.abs(bare - q_rigid).max() > 10 * gaps[2]


def test_with_robot_keeps_the_joints(arm):
    plant = FlexiblePlant(arm, [900.0, 1100.0], [0.1, 0.2], 0.5)
    other = plant.with_robot(arm.with_payload(0.5))
    assert np.array_equal(other.stiffness, plant.stiffness)
    assert np.array_equal(other.motor_inertia, plant.motor_inertia)
    assert np.array_equal(other.motor_damping, plant.motor_damping)
    assert other.robot.name != arm.name


@pytest.mark.parametrize(
    ("text", "K", "J", "D"),
    [
        ("1000", [1000, 1000], None, [0, 0]),
        ("50,0.004", [50, 50], [0.004, 0.004], [0, 0]),
        ("1e4:5e3,0.3:0.1", [1e4, 5e3], [0.3, 0.1], [0, 0]),
        ("1000,0.1,0.5:0", [1000, 1000], [0.1, 0.1], [0.5, 0]),
    ],
)
def test_flexible_option_syntax(text, K, J, D):
    k, j, d = parse_flexible(text, 2)
    assert np.array_equal(k, K) and np.array_equal(d, D)
    assert j is None if J is None else np.array_equal(j, J)


@pytest.mark.parametrize(
    "text", ["", "abc", "1000,", "1,2,3,4", "1:2:3", "-5", "0,0.1", "1000,0", "1000,0.1,-1", "nan"]
)
def test_bad_flexible_option_says_what_is_expected(text):
    with pytest.raises(ReplearnError, match="--flexible takes K"):
        parse_flexible(text, 2)


def test_plant_from_option_defaults_and_warns(arm):
    plant = plant_from_option(arm, "1000")
    assert np.all(plant.motor_inertia > 0) and np.array_equal(plant.stiffness, [1000, 1000])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plant_from_option(arm, "1000,0.1")  # 195 rad/s: fine at 1 ms
    with pytest.warns(ReplearnWarning, match="integrated in 18 parts"):
        plant_from_option(arm, "1e7,0.01")


def test_a_law_made_for_another_plant_is_refused_with_its_reason(arm):
    plant = FlexiblePlant(arm, 1000.0, 0.1)
    with pytest.raises(ReplearnError, match="constraint"):
        learn(plant, make_controller("constrained"), default_motion(arm, 0.1), arm, trials=1)
