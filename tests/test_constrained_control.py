"""The constrained motion-and-force learning controller (5.29)-(5.38) and case 5.4.

The law against its equations (an exact model makes the desired motion and force exact;
(5.37) recomputed from a recorded trial), its refusals, and the issue's must-show: the
thesis's "about 10 %" after 10 trials, measured on all three cases of `replearn reproduce ch5`.
"""

import json

import numpy as np
import pytest

from replearn.cases import case
from replearn.cases.ch5 import (
    ABOUT_10_PERCENT,
    OFFSET,
    PANDA,
    PHI_BOUND,
    THESIS,
    THESIS_GAINS,
    reproduce,
    run_case,
    thesis_setup,
)
from replearn.cli import main
from replearn.controllers.base import Task
from replearn.controllers.constrained import ConstrainedLearning
from replearn.controllers.registry import controller_classes
from replearn.errors import ReplearnError
from replearn.model.loading import load_robot
from replearn.motion.reference import Reference
from replearn.plants.base import Measurement
from replearn.plants.rigid import RigidPlant
from replearn.runs.loop import learn
from replearn.runs.simulate import MeasurementNoise, TrialSettings, run_trial
from replearn.scenarios.surface import surface_setup as setup_from_option


@pytest.fixture(scope="module")
def arm():
    return load_robot("two_link_ch5")


@pytest.fixture(scope="module")
def thesis(arm):
    return thesis_setup(arm, duration=1.0)


@pytest.fixture(scope="module")
def panda_table():
    return setup_from_option(load_robot("panda"), "plane:z=0.30", force=10.0, duration=1.0)


def reset(setup, model, force=None, **gains):
    law = ConstrainedLearning(**gains)
    force = setup.force if force is None else force
    law.reset(Task(Reference(setup.trajectory, force), model, setup.plant.spec))
    law.start_trial(1)
    return law


@pytest.mark.parametrize("which,tol", [("thesis", 1e-9), ("panda", 1e-4)])
def test_with_an_exact_model_the_law_gives_the_desired_acceleration_and_force(
    which, tol, thesis, panda_table
):
    """On the motion with f = f_d (r = 0, e_f = 0), T^T u = A x_d'' + B x_d' + G - T^T f_d:
    the plant then moves exactly as desired along the surface and presses exactly f_d.

    The thesis motion is analytic; the Panda's is differentiated numerically (J q_d' is
    1e-8 m/s, not 0), hence its looser tolerance.
    """
    setup = thesis if which == "thesis" else panda_table
    plant, tr = setup.plant, setup.trajectory
    law = reset(setup, plant.robot)
    f = law.rf.free
    for i in (0, tr.steps // 3):
        y = Measurement(tr.q[i], tr.v[i], force=setup.force[i])
        law.e_f[:] = 0.0
        fb, ff = law.command(i, y)
        assert np.abs(fb).max() < tol * np.abs(ff).max()  # r = 0: no feedback, no learning
        a, lam = plant.accelerations(tr.q[i], tr.v[i], fb + ff)
        assert np.allclose(a[f], tr.a[i, f], atol=10 * tol), (a, tr.a[i])
        assert np.allclose(lam, setup.force[i], atol=10 * tol), lam


def test_with_an_exact_model_what_is_left_is_the_sample_and_hold_error(arm):
    """An exact model leaves only the error of holding u over each step: O(dt), halving with
    dt, and a few per cent of what the 20 % model error gives."""
    errors = []
    for dt in (1e-3, 5e-4):
        setup = thesis_setup(arm, duration=1.0, dt=dt)
        h = run_case(setup, dict(THESIS_GAINS), trials=1, model_error=0.0)
        errors.append((h[0].metrics()["mean_abs_force_error"], h.summaries[0].figures))
    (f1, s1), (f2, s2) = errors
    assert 0.4 < f2 / f1 < 0.6, (f1, f2)
    assert 0.4 < s2["rms_surface_error"] / s1["rms_surface_error"] < 0.6
    assert s1["max_abs_phi"] < 1e-10
    nominal = run_case(thesis_setup(arm, duration=1.0), dict(THESIS_GAINS), trials=1)
    assert f1 < 0.1 * nominal[0].metrics()["mean_abs_force_error"]


def test_the_measured_force_follows_the_desired_force(thesis):
    """Twice the force asked: the arm presses twice as hard (the sign of the force law)."""
    model = thesis.plant.robot.nominal(0.2)
    law = reset(thesis, model, force=2 * thesis.force, **THESIS_GAINS)
    trial = run_trial(thesis.plant, law, thesis.trajectory, force_desired=2 * thesis.force)
    late = trial.force[len(trial.force) // 2 :, 0]
    assert abs(np.mean(late) - 20.0) < 1.0, np.mean(late)


def test_learning_law_5_37_recomputed_from_a_recorded_trial(thesis):
    """theta_hat_1(t) - theta_hat_0 = -K_L Y_1(t)^T r_1(t), with Y and r rebuilt here from the
    recorded measurements by (5.29)-(5.32) and the reduced form."""
    model = thesis.plant.robot.nominal(0.2)
    law = reset(thesis, model, **THESIS_GAINS)
    tr = thesis.trajectory
    trial = run_trial(thesis.plant, law, tr, force_desired=thesis.force)
    rf, dt = law.rf, tr.dt
    e_f = np.zeros(2)
    checked = 0
    for i in range(301):
        st = rf.to_reduced(trial.q_measured[i], trial.v_measured[i])
        force_error = trial.force[i] - thesis.force[i]
        e_f_dot = st.T.T @ st.J.T @ force_error if i > 0 else np.zeros(2)
        if i in (5, 100, 300):
            x_d = np.array([tr.q[i, 0], 0.0])  # (joint 1 free, joint 2 constrained)
            xd_dot, xd_ddot = np.array([tr.v[i, 0], 0.0]), np.array([tr.a[i, 0], 0.0])
            e_m, e_m_dot = st.x - x_d, st.xdot - xd_dot
            z = xd_dot - law.lambda1 * e_m + law.lambda2 * e_f
            z_dot = xd_ddot - law.lambda1 * e_m_dot + law.lambda2 * e_f_dot
            r = st.xdot - z
            Y = rf.regressor(model, st, z_dot, z)
            expected = model.parameters - law.kl * (Y.T @ r)
            assert np.allclose(law.theta[i], expected, rtol=1e-9, atol=1e-12)
            assert np.abs(r).max() > 0  # the check is not vacuous
            checked += 1
        e_f = e_f + dt * e_f_dot
    assert checked == 3
    law.learn(trial)
    assert np.array_equal(law.memory, law.theta)  # the next trial starts from these


def test_default_gains_follow_their_formulas(panda_table):
    model = panda_table.plant.robot.nominal(0.2)
    law = reset(panda_table, model)
    c, f = law.rf.constrained, law.rf.free
    a, own = law._along_motion()
    assert np.allclose(law.kd[f], 2 * 10.0 * a[f])
    assert np.allclose(law.lambda2, 0.5 / a) and np.allclose(law.lambda1, 5.0)
    rate = law.kd[c] * law.lambda2[c] / (1 + law.lambda2[c] * a[c])
    assert np.allclose(rate, 20.0)  # the force loop at 2 w
    assert law.kl.shape == model.parameters.shape and np.all(law.kl > 0)
    assert np.allclose(law.kl[::10] * np.maximum(own, 1e-2 * own.max()), 2.0 * law.kd)


def test_bad_gains_and_bad_tasks_are_refused(thesis, arm):
    for bad in (
        {"force_gain": 1.0},
        {"learning": -1.0},
        {"bandwidth": 0.0},
        {"force_bandwidth": -5.0},
    ):
        with pytest.raises(ReplearnError):
            ConstrainedLearning(**bad)
    with pytest.raises(ReplearnError, match="kd"):
        reset(thesis, arm, kd=[1.0, 2.0, 3.0])
    law = ConstrainedLearning()
    with pytest.raises(ReplearnError, match="constraint"):
        law.reset(Task(thesis.trajectory, arm))
    with pytest.raises(ReplearnError, match="desired force"):
        law.reset(Task(Reference(thesis.trajectory, thesis.force[:10]), arm, thesis.plant.spec))
    off = setup_from_option(arm, "plane:z=0.30", duration=1.0)
    with pytest.raises(ReplearnError, match="leaves the constraint"):
        law.reset(Task(off.trajectory, arm, thesis.plant.spec))
    with pytest.raises(ReplearnError, match="does not run on a rigid plant"):
        learn(RigidPlant(arm), law, thesis.trajectory, arm, knowledge=thesis.plant.spec)
    assert controller_classes()["constrained"] is ConstrainedLearning


def test_runs_with_sensor_noise(thesis):
    settings = TrialSettings(noise=MeasurementNoise(0.01, 0.02))
    history = learn(
        thesis.plant,
        ConstrainedLearning(**THESIS_GAINS),
        thesis.reference,
        thesis.plant.robot.nominal(0.2),
        trials=2,
        settings=settings,
    )
    assert all(np.isfinite(t.metrics()["mean_abs_force_error"]) for t in history)


# -- the must-show: `replearn reproduce ch5`, 3 cases x 10 trials of 2 s --------------------
@pytest.fixture(scope="module")
def result():
    return reproduce()


@pytest.mark.parametrize("name", [THESIS, OFFSET, PANDA])
@pytest.mark.slow
def test_after_10_trials_force_velocity_and_position_errors_are_about_10_percent(result, name):
    h = result.runs[name]
    assert len(h) == 10 and h.duration == 2.0 and h.dt == 1e-3
    force = h.series("mean_abs_force_error")
    velocity = h.series("rms_surface_velocity_error")
    position = h.series("rms_surface_error")
    for what, s in (("force", force), ("velocity", velocity), ("position", position)):
        assert s[9] <= ABOUT_10_PERCENT * s[0], (name, what, s[0], s[9], s[9] / s[0])


@pytest.mark.parametrize("name", [THESIS, OFFSET, PANDA])
@pytest.mark.slow
def test_average_force_error_falls_and_the_constraint_holds(result, name):
    h = result.runs[name]
    force = h.series("mean_abs_force_error")
    assert all(b <= a for a, b in zip(force, force[1:], strict=False)), force  # fig. 5.7
    assert max(h.series("max_abs_phi")) < PHI_BOUND


@pytest.mark.slow
def test_the_cases_are_what_they_say(result, arm):
    thesis_run, offset_run, panda_run = (result.runs[n] for n in (THESIS, OFFSET, PANDA))
    assert thesis_run.annotations["gains"]["kd"] == [10.0, 5.0]
    assert thesis_run.annotations["gains"]["lambda1"] == [10.0, 5.0]
    assert thesis_run.annotations["gains"]["lambda2"] == [0.5, 0.5]
    # The thesis case: q2 stays at q2* = pi/2 (T = I); the offset case moves both joints.
    q_thesis = np.concatenate([t.q for t in thesis_run])
    assert np.ptp(q_thesis[:, 1]) < 1e-8 and np.ptp(q_thesis[:, 0]) > 1.0
    q_offset = np.concatenate([t.q for t in offset_run])
    assert np.ptp(q_offset, axis=0).min() > 0.5
    assert panda_run.robot == "panda" and panda_run.resolved.plant == "constrained"
    assert np.allclose(panda_run[0].force_desired, 10.0)


@pytest.mark.slow
def test_every_claim_holds_and_the_json_has_the_per_trial_figures(result):
    assert len(result.claims) == 15
    assert all(c.holds for c in result.claims), result.report()
    data = result.to_dict()
    assert data["case"] == "ch5" and set(data["runs"]) == {THESIS, OFFSET, PANDA}
    for run in data["runs"].values():
        for trial in run["trials"]:
            for key in ("mean_abs_force_error", "rms_surface_error", "rms_surface_velocity_error"):
                assert np.isfinite(trial[key])
    json.dumps(data)


@pytest.mark.slow
def test_cli_reproduce_ch5(tmp_path, capsys):
    out = tmp_path / "ch5.json"
    assert main(["reproduce", "ch5", "--trials", "2", "--json", str(out), "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert {"case", "runs", "claims"} <= set(data) and len(data["runs"][PANDA]["trials"]) == 2
    assert "claims:" in capsys.readouterr().out
    assert case("ch5") is reproduce


def test_reproduce_ch5_refuses_an_arm_that_is_not_two_link():
    with pytest.raises(ReplearnError, match="two-link"):
        reproduce("ur5", trials=1)


def test_run_case_passes_gains_through(thesis):
    h = run_case(thesis, dict(THESIS_GAINS), trials=1)
    assert h.annotations["gains"] == THESIS_GAINS and len(h) == 1
