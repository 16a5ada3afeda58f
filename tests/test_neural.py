"""The neural learning controller of ch. 8 (``neural``): teacher, training data, feedforward."""

import json

import numpy as np
import pytest

import replearn.controllers.neural as neural
from replearn.cli import main
from replearn.controllers.base import Task
from replearn.controllers.computed_torque import ComputedTorque
from replearn.controllers.neural import DEFAULT_BANDWIDTH, NeuralLearning
from replearn.controllers.qfilter import low_pass
from replearn.controllers.registry import make_controller
from replearn.errors import ReplearnError
from replearn.model.loading import load_robot
from replearn.motion.trajectory import thesis_trajectory
from replearn.plants.base import Measurement
from replearn.plants.rigid import RigidPlant
from replearn.runs.api import run
from replearn.runs.loop import learn
from replearn.runs.simulate import MeasurementNoise, TrialSettings, run_trial


@pytest.fixture(scope="module")
def case():
    """The thesis's arm, its model and motion, and a 1 s version of the motion."""
    true, model = load_robot("two_link_ch8"), load_robot("two_link_ch8_nominal")
    return true, model, thesis_trajectory("ch8"), thesis_trajectory("ch8", duration=1.0)


def fast() -> NeuralLearning:
    return NeuralLearning(epochs=5, teacher_epochs=15)


def test_registered_under_its_name():
    assert isinstance(make_controller("neural"), NeuralLearning)


def test_network_is_the_thesis_6_25_35_2_on_two_links(case):
    true, model, traj, _ = case
    law = NeuralLearning()
    law.reset(Task(traj, model))
    assert law.network.sizes == (6, 25, 35, 2)
    law = NeuralLearning(hidden=(10,))
    law.reset(Task(traj, model))
    assert law.network.sizes == (6, 10, 2)


def test_teacher_trial_is_computed_torque_on_the_model(case):
    true, model, _, traj = case
    plant = RigidPlant(true)
    law, teacher = NeuralLearning(), ComputedTorque(bandwidth=DEFAULT_BANDWIDTH)
    for c in (law, teacher):
        c.reset(Task(traj, model))
    a = run_trial(plant, law, traj, 1, TrialSettings(), np.random.default_rng(3))
    b = run_trial(plant, teacher, traj, 1, TrialSettings(), np.random.default_rng(3))
    for key in ("u", "u_feedback", "u_feedforward", "q", "v"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    assert a.record.figures == {"feedforward": "teacher"}


def test_feedforward_is_computed_before_the_trial_and_fixed_within_it(case):
    true, model, _, traj = case
    plant = RigidPlant(true)
    law = fast()
    law.reset(Task(traj, model))
    law.learn(run_trial(plant, law, traj, 1))
    weights = [w.copy() for w in law.network.weights]
    expected = law.network.predict(law.desired_inputs)
    events = []
    predict, command = law.network.predict, law.command
    law.network.predict = lambda X: (events.append("predict"), predict(X))[1]
    law.command = lambda i, y: (events.append("command"), command(i, y))[1]
    trial = run_trial(plant, law, traj, 2, TrialSettings(noise=MeasurementNoise()))
    # One evaluation of the network, before the first command; none during the trial.
    assert events[0] == "predict" and events.count("predict") == 1
    assert events.count("command") == traj.steps
    np.testing.assert_array_equal(trial.u_feedforward, expected)
    np.testing.assert_allclose(
        trial.u_feedback,
        -law.kp * (trial.q_measured[:-1] - traj.q[:-1])
        - law.kd * (trial.v_measured[:-1] - traj.v[:-1]),
    )
    for w, w0 in zip(law.network.weights, weights, strict=True):
        np.testing.assert_array_equal(w, w0)
    # Whatever the measurement, the feedforward at sample i is the precomputed one.
    rng = np.random.default_rng(0)
    for i in (0, 7, traj.steps - 1):
        y = Measurement(q=rng.normal(size=2), v=rng.normal(size=2))
        np.testing.assert_array_equal(law.command(i, y)[1], expected[i])


def test_training_data_are_measured_state_desired_acceleration_and_applied_torque(case):
    true, model, _, traj = case
    law = NeuralLearning(smooth=0, samples=250)
    law.reset(Task(traj, model))
    settings = TrialSettings(noise=MeasurementNoise())
    trial = run_trial(RigidPlant(true), law, traj, 1, settings, np.random.default_rng(1))
    X, Y = law.training_data(trial)
    stride = int(np.ceil(traj.steps / 250))
    n = 2
    np.testing.assert_array_equal(X[:, :n], trial.q_measured[:-1:stride])
    np.testing.assert_array_equal(X[:, n : 2 * n], trial.v_measured[:-1:stride])
    np.testing.assert_array_equal(X[:, 2 * n :], traj.a[:-1:stride])
    np.testing.assert_array_equal(Y, trial.u[::stride])
    assert not np.allclose(X[:, :n], trial.q[:-1:stride])  # the noisy reading, not the truth


def test_each_training_warm_starts_from_the_last_weights(case, monkeypatch):
    true, model, _, traj = case
    calls = []
    real_train = neural.train

    def spy(net, X, Y, **kw):
        calls.append((net, [w.copy() for w in net.weights], kw))
        report = real_train(net, X, Y, **kw)
        calls[-1] += ([w.copy() for w in net.weights],)
        return report

    monkeypatch.setattr(neural, "train", spy)
    law = NeuralLearning(epochs=3, teacher_epochs=7, alpha=0.2)
    history = learn(RigidPlant(true), law, traj, model, trials=3)
    assert len(calls) == 2  # after trials 1 and 2, not after the last
    (net1, _, kw1, after1), (net2, before2, kw2, _) = calls
    assert net1 is net2
    for a, b in zip(after1, before2, strict=True):
        np.testing.assert_array_equal(a, b)
    assert kw1["epochs"] == 7 and "alpha" not in kw1
    assert kw2["epochs"] == 3 and kw2["alpha"] == 0.2
    summary = [s.figures for s in history.summaries]
    assert summary[0]["feedforward"] == "teacher"
    assert [s["train_epochs"] for s in summary[1:]] == [7, 3]
    assert all(0 < s["train_nmse"] < 1 for s in summary[1:])


def test_low_pass_keeps_the_motion_and_removes_white_noise():
    dt = 1e-3
    t = np.arange(0, 2, dt)
    slow = np.column_stack([np.sin(2.5 * t), np.cos(5 * t)])
    np.testing.assert_allclose(low_pass(slow, 10.0, dt), slow, atol=3e-3)
    noise = np.random.default_rng(0).normal(size=(t.size, 2))
    assert np.std(low_pass(noise, 10.0, dt)) < 0.25 * np.std(noise)


def test_filtering_the_training_data_is_what_makes_it_learn_under_noise(case):
    """The module docstring's reason for ``smooth``: unfiltered, noise stalls the learning."""
    true, model, traj, _ = case
    settings = TrialSettings(noise=MeasurementNoise())
    last = {}
    for smooth in (0.0, 10.0):
        h = learn(
            RigidPlant(true),
            NeuralLearning(smooth=smooth),
            traj,
            model,
            trials=5,
            settings=settings,
        )
        last[smooth] = h.series("abs_sum_error")[-1]
    assert last[10.0] < 0.5 * last[0.0], last


@pytest.mark.parametrize("robot", ["panda", "ur5", "kinova", "two_link_ch8"])
def test_runs_on_any_robot_and_learns(robot):
    h = run(robot, controller="neural", trials=3)
    e = h.series("rms_error")
    assert all(np.isfinite(e)), e
    assert e[2] < 0.5 * e[0], e
    assert h.series("feedback_share")[2] < h.series("feedback_share")[0]


def test_command_line_run_and_json(tmp_path, capsys):
    out = tmp_path / "run.json"
    code = main(
        [
            "run",
            "two_link_ch8",
            "--controller",
            "neural",
            "--trials",
            "2",
            "--quiet",
            "--gain",
            "hidden=10,12",
            "--gain",
            "epochs=3",
            "--gain",
            "teacher_epochs=5",
            "--gain",
            "method=momentum",
            "--json",
            str(out),
        ]
    )
    assert code == 0
    trials = json.loads(out.read_text())["trials"]
    assert trials[0]["feedforward"] == "teacher"
    assert trials[1]["feedforward"] == "network" and trials[1]["train_epochs"] == 5


@pytest.mark.parametrize(
    "options, words",
    [
        ({"hidden": (25, 0)}, "hidden"),
        ({"hidden": 2.5}, "hidden"),
        ({"hidden": "wide"}, "hidden"),
        ({"method": "lbfgs"}, "method"),
        ({"epochs": 0}, "epochs"),
        ({"epochs": 2.5}, "epochs"),
        ({"teacher_epochs": True}, "teacher_epochs"),
        ({"alpha": -1}, "alpha"),
        ({"smooth": float("nan")}, "smooth"),
        ({"bandwidth": 0}, "bandwidth"),
        ({"samples": 3}, "samples"),
    ],
)
def test_bad_options_are_refused(options, words):
    with pytest.raises(ReplearnError, match=words):
        NeuralLearning(**options)


def test_bad_gains_and_cutoff_are_refused_at_reset(case):
    _, model, traj, _ = case
    with pytest.raises(ReplearnError, match="kp"):
        NeuralLearning(kp=[1.0, 2.0, 3.0]).reset(Task(traj, model))
    with pytest.raises(ReplearnError, match="Nyquist"):
        NeuralLearning(smooth=600).reset(Task(traj, model))
