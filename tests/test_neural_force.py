"""Ch. 9: the task-space teacher (9.8)-(9.16), the neural force controller, ``reproduce ch9``."""

import numpy as np
import pytest

from replearn.cases import ch9
from replearn.controllers.base import Task
from replearn.controllers.computed_torque import ComputedTorque
from replearn.controllers.neural_force import NeuralForce
from replearn.controllers.registry import make_controller
from replearn.controllers.task_space_teacher import TaskSpaceTeacher, force_gain
from replearn.errors import ReplearnError
from replearn.model.loading import load_robot
from replearn.motion.trajectory import default_motion
from replearn.plants.base import Measurement
from replearn.plants.contact import Wall, WallContact
from replearn.plants.rigid import RigidPlant
from replearn.runs.loop import learn
from replearn.runs.simulate import run_trial
from replearn.scenarios import make_setup


@pytest.fixture(scope="module")
def arm():
    return load_robot("two_link_ch8")


@pytest.fixture(scope="module")
def wall_setup(arm):
    return ch9.thesis_setup(arm)


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_teacher_linearises_exactly_with_the_measured_force(arm, wall_setup):
    """(9.16) as printed (kf = -1) on the exact model: X'' = f, so the start stays on X_d.

    What is left is the sampling (the command held over 1 ms): 100 times less than the
    ch. 9 model's error.
    """
    s = wall_setup
    errors = {}
    for model in (arm, load_robot("two_link_ch9_nominal")):
        law = TaskSpaceTeacher(kf=-1.0)
        law.reset(Task(s.reference, model, s.plant.spec))
        trial = run_trial(s.plant, law, s.trajectory, force_desired=s.force)
        errors[model.name] = _rms(trial.error)
        if model is arm:
            np.testing.assert_allclose(trial.force, 10.0, atol=0.5)
    assert errors[arm.name] < 1e-4
    assert errors[arm.name] < 0.01 * errors["two_link_ch9_nominal"]


def test_teacher_tracks_a_redundant_robot_in_free_space():
    """On the Panda (7 joints, 3 task rows) the null-space term keeps the joints on q_d.

    On the exact model it is as good as joint-space computed torque at the same w (what is
    left is the sampling of both).
    """
    panda = load_robot("panda")
    traj = default_motion(panda, duration=0.5)
    law = TaskSpaceTeacher()
    law.reset(Task(traj, panda))
    assert law.E.shape == (3, 3)
    trial = run_trial(RigidPlant(panda), law, traj)
    reference = ComputedTorque(bandwidth=law.options.bandwidth)
    reference.reset(Task(traj, panda))
    ct = run_trial(RigidPlant(panda), reference, traj)
    assert _rms(trial.error) < 1.5 * _rms(ct.error) < 1e-3


def test_teacher_task_rows_of_a_planar_arm_are_its_plane(arm, wall_setup):
    law = TaskSpaceTeacher()
    law.reset(Task(wall_setup.reference, arm, wall_setup.plant.spec))
    assert law.E.shape == (3, 2)
    np.testing.assert_allclose(np.abs(law.E[1]), 0.0, atol=1e-12)  # world y: out of plane
    assert np.linalg.norm(law.normal) == pytest.approx(1.0)


def test_teacher_refuses_a_wall_along_which_the_frame_cannot_press(arm):
    setup = make_setup(arm, wall="x=0.7")
    # world y: out of the arm's plane
    across = WallContact(Wall([0, 0.1, 0], [0, 1, 0]), setup.plant.frame)
    with pytest.raises(ReplearnError, match="normal"):
        TaskSpaceTeacher().reset(Task(setup.reference, arm, across))


def test_force_feedback_reduces_the_force_error_of_a_wrong_model(arm, wall_setup):
    """The ch. 9 model (masses off): the P force feedback brings f closer to 10 N."""
    model = load_robot("two_link_ch9_nominal")
    s = wall_setup
    errors = {}
    for kf in (0.0, 1.0):
        law = TaskSpaceTeacher(kf=kf)
        law.reset(Task(s.reference, model, s.plant.spec))
        trial = run_trial(s.plant, law, s.trajectory, force_desired=s.force)
        errors[kf] = float(np.mean(np.abs(trial.force - 10.0)))
    assert errors[1.0] < 0.7 * errors[0.0]


def test_force_gain_keeps_the_sampled_loop_damped():
    assert force_gain(100.0, 1e4, 1e-3) == 1.0
    assert force_gain(100.0, 1e6, 1e-3) == pytest.approx(0.1)
    # The loop's damping left, c - kf K_e dt / 2, stays at half of c or more.
    for k in (1e3, 1e5, 1e7):
        kf = force_gain(50.0, k, 1e-3)
        assert 50.0 - kf * k * 1e-3 / 2 >= 25.0 - 1e-9


def test_neural_force_inputs_and_feedback(arm, wall_setup):
    s = wall_setup
    law = make_controller("neural-force")
    assert isinstance(law, NeuralForce)
    law.reset(Task(s.reference, load_robot("two_link_ch9_nominal"), s.plant.spec))
    assert law.network.sizes == (7, 25, 35, 2)  # the thesis's N_{7,25,35,2}
    np.testing.assert_allclose(law.desired_inputs[:, -1], 10.0)
    trial = run_trial(s.plant, law, s.trajectory, force_desired=s.force)
    X, Y = law.training_data(trial)
    assert X.shape[1] == 7 and Y.shape[1] == 2
    assert 9.0 < X[:, -1].mean() < 11.0  # the measured force is the 7th input
    law.learn(trial)
    assert law.network.x_scale[-1] >= 10.0  # the force input keeps a scale of |F_d|
    law.start_trial(2)
    assert not law.teaching
    # On the desired state and force the feedback is 0; a force above the desired pushes
    # less hard along the normal.
    q, v = s.trajectory.q[100], s.trajectory.v[100]
    fb0, _ = law.command(100, Measurement(q, v, force=np.array([10.0])))
    np.testing.assert_allclose(fb0, 0.0, atol=1e-9)
    fb, _ = law.command(100, Measurement(q, v, force=np.array([12.0])))
    Jn = np.array([1.0, 0, 0]) @ arm.frame_jacobian(q, "tip")[:3]
    assert Jn @ np.linalg.solve(arm.mass_matrix(q), fb) < 0


def test_neural_force_refuses_a_task_without_a_wall(arm):
    traj = default_motion(arm, duration=0.2)
    with pytest.raises(ReplearnError, match="--wall"):
        NeuralForce().reset(Task(traj, arm))
    with pytest.raises(ReplearnError, match="kf"):
        NeuralForce(kf=-1.0)
    with pytest.raises(ReplearnError, match="compliant wall"):
        learn(RigidPlant(arm), NeuralForce(), traj, arm, trials=1)


def test_neural_force_runs_on_the_panda_table():
    """replearn run panda --controller neural-force --wall 'z<...' (short): the error falls."""
    import replearn

    history = replearn.run(
        "panda", controller="neural-force", wall="z<0.39", trials=3, duration=1.0
    )
    f = history.series("mean_abs_force_error")
    assert f[-1] < 0.6 * f[0]
    assert history.to_dict()["trials"][1]["feedforward"] == "network"


# -- replearn reproduce ch9, as the issue states it ------------------------------------------------
@pytest.fixture(scope="module")
def case():
    return ch9.reproduce()


@pytest.mark.slow
def test_ch9_force_error_falls_across_trials(case):
    """The mean |f - 10 N| over the contact phase falls from trial to trial."""
    f = case.runs["thesis"].series("mean_abs_force_error")
    assert len(f) == ch9.TRIALS
    assert all(a > b for a, b in zip(f, f[1:], strict=False)), f
    assert f[-1] < 0.2 * f[0]
    first = case.claims[0]
    assert first.holds, first


@pytest.mark.slow
def test_ch9_stiffness_boundary(case):
    """A stiff enough wall stops the learning: the sweep finds where."""
    sweep = next(c for c in case.claims if c.claim.startswith("(9.5)"))
    assert sweep.holds, sweep
    boundary = sweep.measured["fails from K_e"]
    ratios = {k: v for k, v in sweep.measured.items() if k.startswith("K_e=")}
    assert ratios[f"K_e={ch9.STIFFNESS:g}"] <= ch9.WORKS
    assert ratios[f"K_e={max(ch9.SWEEP):g}"] > ch9.WORKS
    assert ch9.STIFFNESS < boundary <= max(ch9.SWEEP)


@pytest.mark.slow
def test_ch9_fixed_force_gain_loses_the_stiff_wall_and_the_panda_learns(case):
    for c in case.claims[3:]:
        assert c.holds, c
    out = case.to_dict()
    assert set(out) >= {"case", "runs", "claims"}
    assert out["runs"]["thesis"]["trials"][0]["mean_abs_force_error"] > 0
    assert "mean_abs_force_error" in case.report().splitlines()[0]
