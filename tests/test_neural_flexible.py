"""Ch. 10: the flexible-joint teacher (10.2)-(10.3), the neural controller, ``reproduce ch10``."""

import numpy as np
import pytest

from replearn.cases import ch10
from replearn.controllers.base import Task
from replearn.controllers.neural_flexible import (
    FlexibleTeacher,
    NeuralFlexible,
    desired_motor_velocity,
    spring_damping,
)
from replearn.controllers.registry import controller_classes, make_controller
from replearn.errors import ReplearnError
from replearn.model.loading import load_robot
from replearn.motion.trajectory import thesis_trajectory
from replearn.plants.base import Measurement
from replearn.plants.flexible import FlexiblePlant
from replearn.runs.loop import learn
from replearn.runs.simulate import run_trial


@pytest.fixture(scope="module")
def arm():
    return load_robot("two_link_ch10")


@pytest.fixture(scope="module")
def traj():
    return thesis_trajectory("ch10")


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_teacher_is_10_2_10_3(arm, traj):
    """u = (M + J) v' + C q' + g + Kv (q1' - q2'), split into feedback and feedforward."""
    K, J = np.array([1000.0, 800.0]), np.array([0.1, 0.05])
    law = FlexibleTeacher(K, J)
    law.reset(Task(traj, arm))
    np.testing.assert_allclose(law.kv, 2 * np.sqrt(K * J))  # below the cap 0.5 J / dt
    rng = np.random.default_rng(0)
    i = 700
    q = traj.q[i] + 0.01 * rng.standard_normal(2)
    v = traj.v[i] + 0.1 * rng.standard_normal(2)
    motor_v = v + rng.standard_normal(2)
    fb, ff = law.command(i, Measurement(q, v, motor_q=q, motor_v=motor_v))
    a = traj.a[i] - law.kd * (v - traj.v[i]) - law.kp * (q - traj.q[i])
    u = (arm.mass_matrix(q) + np.diag(J)) @ a + arm.nonlinear_effects(q, v)
    u += law.kv * (v - motor_v)
    np.testing.assert_allclose(fb + ff, u, atol=1e-10)
    with pytest.raises(ReplearnError, match="motor"):
        law.command(i, Measurement(q, v))


def test_teacher_tracks_stiff_joints_as_rigid_computed_torque(arm, traj):
    """As K grows the plant is the rigid arm with J added, which (10.3) inverts exactly."""
    errors = []
    for K in (1e3, 1e5):
        plant = FlexiblePlant(arm, K, 0.05)
        law = FlexibleTeacher(plant.stiffness, plant.motor_inertia)
        law.reset(Task(traj, arm))
        errors.append(_rms(run_trial(plant, law, traj).error))
    assert errors[1] < 0.05 * errors[0]


def test_spring_damping_is_capped_for_the_sample_time():
    K, J = np.array([1e3, 1e6]), np.array([0.1, 0.1])
    kv = spring_damping(K, J, 1e-3)
    assert kv[0] == pytest.approx(2 * np.sqrt(1e3 * 0.1))
    assert kv[1] == pytest.approx(0.5 * 0.1 / 1e-3)


def test_desired_motor_velocity_holds_the_link(arm, traj):
    K = np.array([1000.0, 1000.0])
    v2 = desired_motor_velocity(arm, traj, K)
    tau = np.array(
        [arm.inverse_dynamics(q, v, a) for q, v, a in zip(traj.q, traj.v, traj.a, strict=True)]
    )
    theta = traj.q + tau / K
    np.testing.assert_allclose(v2[5:-5], np.gradient(theta, traj.dt, axis=0)[5:-5], atol=1e-4)
    # Stiff joints: the motor moves with the link.
    np.testing.assert_allclose(desired_motor_velocity(arm, traj, K * 1e6), traj.v, atol=1e-5)


def test_neural_flexible_inputs_gains_and_feedback(arm, traj):
    plant = FlexiblePlant(arm, 1000.0, 0.1)
    law = make_controller("neural-flexible")
    assert isinstance(law, NeuralFlexible)
    law.reset(Task(traj, load_robot("two_link_ch10_nominal"), plant.spec))
    assert law.network.sizes == (8, 20, 40, 2)  # the thesis's N_{8,20,40,2}
    kv = spring_damping(plant.stiffness, plant.motor_inertia, traj.dt)
    np.testing.assert_allclose(law.kv, kv)
    np.testing.assert_allclose(law.desired_inputs[:, 4:6], law.motor_velocity_desired[:-1])
    trial = run_trial(plant, law, traj)
    X, Y = law.training_data(trial)
    assert X.shape[1] == 8 and Y.shape[1] == 2
    # The third block is the measured motor velocity (filtered), not the link's.
    stride = int(np.ceil(traj.steps / law.options.samples))
    motor = trial.motor_v[: traj.steps : stride]
    assert _rms(X[:, 4:6] - motor) < 0.1 * _rms(motor)
    law.learn(trial)
    law.start_trial(2)
    assert not law.teaching
    # Zero feedback on the desired motion (the spring damping acts on the deflection rate's
    # departure from the desired one), and the spring damping opposes a faster motor.
    i = 900
    q, v, v2 = traj.q[i], traj.v[i], law.motor_velocity_desired[i]
    fb0, _ = law.command(i, Measurement(q, v, motor_q=q, motor_v=v2))
    np.testing.assert_allclose(fb0, 0.0, atol=1e-9)
    fb, _ = law.command(i, Measurement(q, v, motor_q=q, motor_v=v2 + np.array([1.0, 0.0])))
    assert fb[0] < 0 and fb[1] == pytest.approx(0.0, abs=1e-9)


def test_neural_flexible_needs_k_and_j_and_a_flexible_plant(arm, traj):
    with pytest.raises(ReplearnError, match="stiffness"):
        NeuralFlexible().reset(Task(traj, arm))
    law = NeuralFlexible(stiffness=1000.0, motor_inertia=0.1)
    law.reset(Task(traj, arm))  # given as options, no info needed
    from replearn.plants.rigid import RigidPlant

    with pytest.raises(ReplearnError, match="flexible"):
        learn(RigidPlant(arm), NeuralFlexible(stiffness=1e3, motor_inertia=0.1), traj, arm)


def test_a_flexible_capable_neural_law_is_registered():
    classes = controller_classes()
    assert FlexiblePlant in classes["neural-flexible"].plants


def test_run_neural_flexible_from_the_command_line_api():
    import replearn

    history = replearn.run(
        "two_link_ch10", controller="neural-flexible", flexible="1000,0.05", trials=3
    )
    e = history.series("rms_error")
    assert e[-1] < 0.5 * e[0]
    assert history.resolved.plant == "flexible"


# -- replearn reproduce ch10, as the issue states it --------------------------------------------
@pytest.fixture(scope="module")
def case():
    return ch10.reproduce()


@pytest.mark.slow
def test_ch10_error_after_8_learning_trials(case):
    """The issue's bar: RMS link error after 8 learning trials <= 10 % of the teacher's.

    Met on the thesis arm with our J = 0.1 kg m^2 (9.9 %, narrowly: the controller's
    docstring says what limits it), with a lighter motor, and on the Panda.
    """
    e = case.runs["thesis"].series("rms_error")
    assert len(e) == ch10.TRIALS == 9
    assert max(e[1:]) < 0.5 * e[0]  # the learning steps all beat the teacher, by 2x
    bar = next(c for c in case.claims if c.claim.startswith("(issue) RMS link error"))
    assert bar.measured == pytest.approx(e[-1] / e[0])
    assert bar.holds and e[-1] <= ch10.CONVERGED_FRACTION * e[0]
    light = case.runs["J=0.02"].series("rms_error")
    assert light[-1] <= ch10.CONVERGED_FRACTION * light[0]
    panda = case.runs["panda"].series("rms_error")
    assert panda[-1] <= ch10.CONVERGED_FRACTION * panda[0]


@pytest.mark.slow
def test_ch10_claims_and_json(case):
    falls = case.claims[0]
    assert falls.holds, falls
    sweep = next(c for c in case.claims if c.claim.startswith("(ours)"))
    ratios = list(sweep.measured.values())
    assert ratios[0] < ratios[-1]  # the lightest motor leaves less error than the heaviest
    start = next(c for c in case.claims if "rest start" in str(c.measured))
    assert start.holds, start  # starting on q_d''(0), motors included, removes part of it
    out = case.to_dict()
    assert set(out) >= {"case", "runs", "claims"}
    assert out["runs"]["thesis"]["resolved"]["plant"] == "flexible"


def test_the_plant_starts_on_the_desired_motion_motors_included(arm, traj):
    plant = FlexiblePlant(arm, 1000.0 * np.ones(2), 0.1 * np.ones(2))
    x = plant.initial_state(traj.q[0], traj.v[0], traj.a[0])
    np.testing.assert_allclose(plant.derivative(x, np.zeros(2))[4:6], traj.a[0], atol=1e-9)
    np.testing.assert_allclose(x[:2], traj.q[0])
    moved = plant.with_robot(arm.with_payload(0.1))
    assert moved.start == "desired"
    rest = FlexiblePlant(arm, 1000.0 * np.ones(2), 0.1 * np.ones(2), start="rest")
    x = rest.initial_state(traj.q[0], traj.v[0], traj.a[0])
    np.testing.assert_allclose(rest.derivative(x, np.zeros(2))[4:6], 0.0, atol=1e-9)
    assert rest.with_robot(arm).start == "rest"
