"""The model fitted to a trial (replearn.analysis.identify) and norm-optimal's use of it."""

import numpy as np
import pytest

import replearn
from replearn import learn, load_robot
from replearn.analysis.identify import FIT_TOLERANCE, fit_parameters
from replearn.controllers.base import Task
from replearn.controllers.norm_optimal import NormOptimal
from replearn.controllers.pd import PD
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.model.differences import with_armature
from replearn.motion.trajectory import default_motion
from replearn.plants import RigidPlant
from replearn.plants.flexible import FlexibleJoints, FlexiblePlant
from replearn.plants.friction import FrictionPlant
from replearn.runs.simulate import run_trial


def _relative(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def _dynamics_error(model, true, trial):
    """Largest relative error of M and of g over five samples of the trial."""
    worst_M = worst_g = 0.0
    zero = np.zeros(true.dof)
    for i in np.linspace(0, trial.q.shape[0] - 1, 5).astype(int):
        q = trial.q[i]
        worst_M = max(worst_M, _relative(model.mass_matrix(q), true.mass_matrix(q)))
        g_true = true.nonlinear_effects(q, zero)
        worst_g = max(worst_g, _relative(model.nonlinear_effects(q, zero), g_true))
    return worst_M, worst_g


def _pd_trial(plant, model, tr):
    law = PD()
    law.reset(Task(tr, model))
    return run_trial(plant, law, tr)


def test_with_parameters_gives_back_the_same_dynamics(panda):
    copy = panda.with_parameters(panda.parameters)
    q, v, a = np.full(7, 0.3), np.full(7, -0.2), np.full(7, 0.5)
    assert np.allclose(copy.inverse_dynamics(q, v, a), panda.inverse_dynamics(q, v, a), atol=1e-12)
    with pytest.raises(ReplearnError, match="10 inertial parameters per body"):
        panda.with_parameters(np.ones(3))


@pytest.mark.parametrize("name", ["panda", "kinova"])
def test_one_trial_gives_the_true_dynamics_back(name):
    true = load_robot(name)
    nominal = true.nominal(0.2)
    tr = default_motion(true, duration=1.0)
    trial = _pd_trial(RigidPlant(true), nominal, tr)
    fit = fit_parameters(nominal, trial)
    M_fit, g_fit = _dynamics_error(fit.robot, true, trial)
    M_nom, g_nom = _dynamics_error(nominal, true, trial)
    print(
        f"{name}: residual {fit.residual:.1e} (nominal {fit.start_residual:.1e}); M off by "
        f"{M_fit:.1e} (nominal {M_nom:.1e}), g by {g_fit:.1e} (nominal {g_nom:.1e})"
    )
    assert fit.used and fit.why == ""
    assert fit.residual < 1e-6 < fit.start_residual
    assert M_fit < 1e-3 * M_nom
    assert g_fit < 3e-2 * g_nom


def test_flexible_joints_are_fitted_from_the_spring_torque(panda):
    nominal = panda.nominal(0.2)
    joints = FlexibleJoints(np.full(7, 1e4), np.full(7, 0.1), np.zeros(7))
    plant = FlexiblePlant(panda, joints.stiffness, joints.motor_inertia, joints.damping)
    tr = default_motion(panda, duration=1.0)
    law = NormOptimal()
    law.reset(Task(tr, nominal, joints))
    trial = run_trial(plant, law, tr)
    fit = fit_parameters(nominal, trial, joints)
    M_fit, _ = _dynamics_error(fit.robot, panda, trial)
    M_nom, _ = _dynamics_error(nominal, panda, trial)
    print(
        f"flexible Panda: residual {fit.residual:.1e}; M off by {M_fit:.1e} (nominal {M_nom:.1e})"
    )
    assert fit.used
    assert M_fit < 0.1 * M_nom  # measured 0.054: the spring torque moves within a sample
    with pytest.raises(ReplearnError, match="motor positions"):
        fit_parameters(nominal, _pd_trial(RigidPlant(panda), nominal, tr), joints)


class SprungPlant(RigidPlant):
    """The rigid arm with a spring at every joint that no model here knows: 40 N m/rad."""

    def derivative(self, x, u):
        n = self.robot.dof
        return super().derivative(x, u - 40.0 * x[:n])


def test_torques_the_model_cannot_explain_leave_the_nominal_model():
    robot = load_robot("two_link_ch4")
    nominal = robot.nominal(0.2)
    trial = _pd_trial(SprungPlant(robot), nominal, default_motion(robot, duration=1.0))
    fit = fit_parameters(nominal, trial)
    print(f"joint springs: residual {fit.residual:.1e}; {fit.why}")
    assert not fit.used and fit.robot is nominal
    assert fit.residual > FIT_TOLERANCE
    assert "explains the trial's torques" in fit.why


@pytest.mark.slow
def test_joint_friction_is_fitted_where_the_rigid_body_misses(panda):
    """Panda, damping 0.5 / 0.2 N m s/rad and Coulomb friction 0.8 / 0.05 N m (joints 1-4 / 5-7).

    Without its columns the fit refuses (8 % of the torques unexplained); with them it gives
    back D and F_c (to 2e-5, measured) and norm-optimal learns on the fitted plant: trial 3
    1.6e-5 rad against 1.1e-2 on the nominal model (1 s; measured).
    """
    damping = np.array([0.5] * 4 + [0.2] * 3)
    coulomb = np.array([0.8] * 4 + [0.05] * 3)
    plant = FrictionPlant(panda, damping=damping, friction=coulomb)
    nominal = panda.nominal(0.2)
    tr = default_motion(panda, duration=1.0)
    trial = _pd_trial(plant, nominal, tr)
    rigid = fit_parameters(nominal, trial, friction=False)
    fit = fit_parameters(nominal, trial)
    print(
        f"rigid: {rigid.residual:.1e}; with friction {fit.residual:.1e}: "
        f"D {fit.damping}, F {fit.friction}"
    )
    assert not rigid.used
    assert fit.used and fit.residual < 0.1 * rigid.residual
    assert np.allclose(fit.damping, damping, rtol=0.02)
    assert np.allclose(fit.friction, coulomb, rtol=0.02)
    assert isinstance(fit.plant(), FrictionPlant)
    rms = {}
    for identify in (True, False):
        h = learn(plant, NormOptimal(identify=identify), tr, nominal, trials=3)
        rms[identify] = h.series("rms_error")
    print("norm-optimal over friction, with the fit", rms[True], "without", rms[False])
    assert rms[True][2] < 0.05 * rms[False][2]


@pytest.mark.parametrize("name", ["two_link_ch4", pytest.param("kinova", marks=pytest.mark.slow)])
def test_norm_optimal_learns_faster_on_the_fitted_model(name):
    """Trial 2 / trial 1 with and without the fit; the fit is used from trial 1 on."""
    robot = load_robot(name)
    tr = default_motion(robot, duration=1.0)
    out = {}
    for identify in (True, False):
        law = NormOptimal(identify=identify)
        h = learn(RigidPlant(robot), law, tr, robot.nominal(0.2), trials=3, keep="all")
        rms = np.array(h.series("rms_error"))
        out[identify] = rms
        fits = [t.record.model_fit for t in h.trials[1:]]
        assert all((f is not None and f.used) if identify else f is None for f in fits)
    print(f"{name}: RMS with the fit {out[True]}, without {out[False]}")
    assert out[True][2] < 0.5 * out[False][2]
    assert np.all(np.diff(out[True]) < 0)


def test_the_fit_is_off_with_sensor_noise_unless_asked():
    """Accelerations by differences of noisy rates would bias the fit (api.noise_defaults)."""
    from replearn.runs.api import build, config_of

    assert build(config_of("two_link_ch4", controller="norm-optimal")).law.options.identify
    noisy = build(config_of("two_link_ch4", controller="norm-optimal", noise=True)).law
    assert noisy.options.identify is False
    asked = config_of(
        "two_link_ch4", controller="norm-optimal", noise=True, gains={"identify": True}
    )
    assert build(asked).law.options.identify is True


def test_a_fit_that_is_not_used_is_said_once():
    robot = load_robot("two_link_ch4")
    tr = default_motion(robot, duration=0.5)
    with pytest.warns(ReplearnWarning, match="fitted to trial 1 is not used") as said:
        h = learn(SprungPlant(robot), NormOptimal(), tr, robot.nominal(0.2), trials=3, keep="all")
    assert sum("fitted to trial" in str(w.message) for w in said) == 1
    assert [t.record.model_fit.used for t in h.trials[1:]] == [False, False]


def test_regressors_stack_the_per_sample_regressor():
    # the fit's batched regressor is the per-sample one stacked (kinova: continuous joints)
    robot = load_robot("kinova")
    rng = np.random.default_rng(4)
    q, v, a = rng.standard_normal((3, 6, robot.dof))
    stacked = np.vstack([robot.regressor(q[i], v[i], a[i]) for i in range(6)])
    assert np.array_equal(robot.regressors(q, v, a), stacked)


# -- armature and smooth friction (docs/readings.md, "norm-optimal's fit") ------------------


def test_the_fitted_armature_recovers_a_simulated_one():
    """Two links, rotors of 0.05 and 0.02 kg m^2 the model lacks.

    Joint 1's rotor is indistinguishable from body 1's inertia about joint 1 (the two
    columns are the same), so it is the sum M that must come back there; joint 2's rotor
    comes back on its own.
    """
    robot = load_robot("two_link_ch4")
    rotors = np.array([0.05, 0.02])
    true = with_armature(robot, rotors)
    nominal = robot.nominal(0.2)
    trial = _pd_trial(RigidPlant(true), nominal, default_motion(robot, duration=1.0))
    fit = fit_parameters(nominal, trial)
    fitted = np.asarray(fit.robot.model.armature)
    M_fit, g_fit = _dynamics_error(fit.robot, true, trial)
    M_nom, _ = _dynamics_error(nominal, true, trial)
    print(f"armature {fitted} (true {rotors}); residual {fit.residual:.1e}; M off by {M_fit:.1e}"
          f" (nominal {M_nom:.1e})")  # fmt: skip
    assert fit.used and fit.residual < 1e-6
    assert np.all(fitted >= 0.0)
    assert abs(fitted[1] - rotors[1]) < 1e-3 * rotors[1]
    assert M_fit < 1e-3 * M_nom


def test_armature_is_not_fitted_on_flexible_joints(panda):
    nominal = panda.nominal(0.2)
    joints = FlexibleJoints(np.full(7, 1e4), np.full(7, 0.1), np.zeros(7))
    plant = FlexiblePlant(panda, joints.stiffness, joints.motor_inertia, joints.damping)
    tr = default_motion(panda, duration=0.3)
    law = NormOptimal()
    law.reset(Task(tr, nominal, joints))
    fit = fit_parameters(nominal, run_trial(plant, law, tr), joints)
    assert np.array_equal(fit.robot.model.armature, nominal.model.armature)


def test_smooth_friction_is_fitted_on_the_hand_less_panda_with_its_friction():
    """The hand-less Panda with Gaz et al.'s sigmoid friction, norm-optimal's first trial.

    The rigid fit is not used; with the friction columns the fit is, with a smooth sign (the
    robot's sigmoids are smooth: 2 / s >= 0.12 rad/s).
    """
    from replearn.analysis.identify import FIT_SPEEDS
    from replearn.runs.api import build, config_of

    config = config_of("panda", remove_tool="panda_hand", joint_friction="panda", model_error=0.0)
    built = build(config)
    law = NormOptimal()
    law.reset(Task(built.trajectory, built.nominal))
    trial = run_trial(built.plant, law, built.trajectory)
    rigid = fit_parameters(built.nominal, trial, friction=False)
    fit = fit_parameters(built.nominal, trial)
    print(f"rigid {rigid.residual:.2e} ({rigid.why}); friction {fit.residual:.2e} "
          f"v_s {fit.stiction_speed}, F_c {fit.friction}")  # fmt: skip
    assert fit.used and fit.friction is not None
    assert fit.stiction_speed > min(FIT_SPEEDS)
    assert fit.residual < rigid.residual
    assert isinstance(fit.plant(), FrictionPlant)
    assert fit.plant().stiction_speed == fit.stiction_speed


@pytest.mark.slow
@pytest.mark.parametrize(
    "fields",
    [{"armature": 0.1}, {"remove_tool": "panda_hand", "joint_friction": "panda"}],
    ids=["armature 0.1", "no hand + friction"],
)
def test_norm_optimal_meets_the_bar_on_the_realistic_cases(fields):
    """Issue 21's bar, benchmarks/realistic_cases.py's cases: trial 5 / trial 1 <= 1e-3."""
    from replearn.runs.api import config_of, run

    h = run(config_of("panda", controller="norm-optimal", trials=5, model_error=0.0, **fields))
    rms = h.series("rms_error")
    print(fields, rms[4] / rms[0])
    assert rms[4] <= 1e-3 * rms[0]


def test_a_fit_says_how_well_it_explains_another_trial():
    """Fit.residual_on: on its own trial about its residual; the nominal's about its own."""
    from replearn.analysis.identify import Fit

    true = load_robot("two_link_ch4")
    nominal = true.nominal(0.2)
    tr = default_motion(true, duration=1.0)
    plant = FrictionPlant(true, np.array([0.3, 0.2]), np.array([0.5, 0.4]), 0.05)
    trial = _pd_trial(plant, nominal, tr)
    fit = fit_parameters(nominal, trial)
    assert fit.used and fit.friction is not None and fit.residual > 1e-6
    assert 0.3 * fit.residual <= fit.residual_on(trial) <= 3.0 * fit.residual
    as_given = Fit(nominal, fit.start_residual, fit.start_residual, False)
    assert as_given.residual_on(trial) > 10 * fit.residual_on(trial)
    assert 0.5 * fit.start_residual <= as_given.residual_on(trial) <= 2.0 * fit.start_residual


def test_norm_optimal_keeps_a_fit_that_still_explains_the_trial():
    """After update 1, a fit that explains the next trial as well is not fitted again."""
    true = load_robot("two_link_ch4")
    tr = default_motion(true, duration=1.0)
    law = NormOptimal()
    history = learn(RigidPlant(true), law, tr, trials=3, model=true.nominal(0.2), keep="all")
    assert law.fit is not None and law.fit.used
    fits = [t.record.model_fit for t in history.trials[1:]]
    assert len(fits) == 2 and all(f is not None and f.used for f in fits)
    assert fits[1].residual == fits[0].residual, "trial 2's update kept trial 1's fit"
    assert law.fit.residual_on(history.trials[-1]) <= 1.1 * law.fit.residual + 1e-6


@pytest.mark.slow
def test_norm_optimal_on_the_handless_panda_with_its_friction_at_the_default_model_error():
    """Issue 21's case: the first update's step on the fit with friction was refused (its
    prediction NaN) and the second trial replayed the first; now the update falls back to the
    fit without friction at once, and the law converges (6 trials of 1 s, about 10 s)."""
    e = np.array(
        replearn.run(
            "panda", controller="norm-optimal", trials=6, duration=1.0,
            joint_friction="panda", remove_tool="panda_hand",
        ).series("rms_error")
    )  # fmt: skip
    assert np.all(np.isfinite(e))
    assert e[1] < 0.5 * e[0], e
    assert e[-1] < 0.1 * e[0], e


def test_a_richer_fit_that_cannot_be_used_does_not_replace_one_that_can():
    """A used fit stays over a richer one with half its residual whose M is indefinite."""
    from replearn.analysis.identify import Fit, _richer

    robot = load_robot("two_link_ch4")
    used = Fit(robot, 4e-3, 0.2, True)
    indefinite = Fit(robot, 1e-3, 0.2, False, "the fitted M is not positive definite")
    better = Fit(robot, 1e-3, 0.2, True)
    assert _richer(used, indefinite) is used
    assert _richer(used, better) is better
    unused = Fit(robot, 4e-2, 0.2, False, "explains the torques to 4 % only")
    assert _richer(unused, indefinite) is indefinite  # neither used: the lower residual
