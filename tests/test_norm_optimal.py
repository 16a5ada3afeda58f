"""Norm-optimal and gradient ILC on the trial model, and the convergence check."""

import warnings

import numpy as np
import pinocchio as pin
import pytest

from replearn import learn as _learn
from replearn import load_robot
from replearn.analysis.solvers import CommandLQ, cg_step, limited_step, qp_step, riccati_step
from replearn.analysis.trial_model import closed_loop, trial_model
from replearn.controllers import make_controller
from replearn.controllers.base import Task
from replearn.controllers.gradient import Gradient
from replearn.controllers.norm_optimal import NormOptimal
from replearn.controllers.pd_feedforward import PDFeedforward
from replearn.errors import ReplearnWarning
from replearn.motion.trajectory import default_motion
from replearn.plants import RigidPlant
from replearn.runs.check import check
from replearn.runs.simulate import run_trial


def learn(*args, **kw):
    """learn() keeping every trial's time series (these tests read every trial's)."""
    return _learn(*args, keep="all", **kw)


def _rms(h):
    return np.array(h.series("rms_error"))


@pytest.fixture(scope="module")
def two_link():
    return load_robot("two_link_ch4")


def test_norm_optimal_two_link_falls_every_trial(two_link):
    h = learn(
        RigidPlant(two_link),
        NormOptimal(),
        default_motion(two_link),
        two_link.nominal(0.2),
        trials=5,
    )
    rms = _rms(h)
    print("two-link norm-optimal RMS per trial:", rms)
    assert np.all(np.diff(rms) < 0)
    assert rms[2] < 1e-2 * rms[0]


@pytest.mark.slow
def test_norm_optimal_panda_reaches_a_thousandth_by_trial_3(panda):
    h = learn(RigidPlant(panda), NormOptimal(), default_motion(panda), panda.nominal(0.2), trials=5)
    rms = _rms(h)
    print("Panda norm-optimal RMS per trial:", rms, "ratio trial 3 / 1:", rms[2] / rms[0])
    assert np.all(np.diff(rms) < 0)
    assert rms[2] <= 1e-3 * rms[0]  # the target


# Trial 3 / trial 1 and trial 5 / trial 1 of the RMS error at the defaults (s = 1e-5, the
# model fitted to each trial, two Gauss-Newton steps on it), 20 % model error, the default
# motion (2 s), 5 trials, measured: Panda 1.1e-4, 6.2e-5; UR5 9.6e-5, 5.6e-5; xArm7 2.5e-4,
# 1.4e-4; Kinova 1.2e-4, 6.6e-5. The third-trial bound is the (1e-3); the fifth-trial
# one the measured with headroom. On the nominal G alone (identify=false, model_steps=1)
# trial 3 was 5.6e-4, 2.0e-3, 5.6e-3, 8.1e-2.
FOUR_ROBOTS = {
    "panda": (1e-3, 1e-4),
    "ur5": (1e-3, 1e-4),
    "xarm7": (1e-3, 2e-4),
    "kinova": (1e-3, 1e-4),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(FOUR_ROBOTS))
def test_norm_optimal_four_robots_fall_every_trial(name):
    robot = load_robot(name)
    h = learn(RigidPlant(robot), NormOptimal(), default_motion(robot), robot.nominal(0.2), trials=5)
    rms = _rms(h)
    third, fifth = FOUR_ROBOTS[name]
    print(
        f"{name} norm-optimal RMS per trial:", rms, "3/1:", rms[2] / rms[0], "5/1:", rms[4] / rms[0]
    )
    assert np.all(np.diff(rms) < 0)
    assert rms[2] <= third * rms[0]
    assert rms[4] <= fifth * rms[0]


def test_riccati_and_cg_give_the_same_step(two_link):
    tr = default_motion(two_link, duration=0.5)
    task = Task(tr, two_link.nominal(0.2))
    # s = 1e-4 (the default until it was 1e-5): at 1e-5 H is 10x worse conditioned and CG's
    # 1e-10 residual leaves the step 1e-6 off; this checks the solvers, not the default.
    law = NormOptimal(s=1e-4)
    law.reset(task)
    trial = run_trial(RigidPlant(two_link), law, tr)
    G = trial_model(law.loop, tr, along=trial)
    e, u = trial.error[1:], trial.u_feedforward
    R = 0.1 * law.S
    exact = riccati_step(G, e, u, law.Q, law.S + R, R)
    iterative, info = cg_step(G, e, u, law.Q, law.S + R, R, iterations=2000)
    print("CG:", info)
    assert np.linalg.norm(iterative - exact) <= 1e-6 * np.linalg.norm(exact)


def _first_update(law, robot, model, tr):
    """Trial 1, the law's update, trial 2: (e1, du, e2, trial 1)."""
    task = Task(tr, model)
    law.reset(task)
    plant = RigidPlant(robot)
    t1 = run_trial(plant, law, tr, 1)
    before = law.H.copy() if isinstance(law, PDFeedforward) else t1.u_feedforward.copy()
    law.learn(t1)
    after = law.H if isinstance(law, PDFeedforward) else law.u
    t2 = run_trial(plant, law, tr, 2)
    return t1.error[1:], after - before, t2.error[1:], t1, t2


@pytest.mark.parametrize("law_name", ["pd-feedforward", "norm-optimal"])
def test_predicted_contraction_matches_measured(two_link, law_name):
    """||e2|| / ||e1|| measured against e1 + G du predicted by the trial model.

    Tolerance: the prediction with the law's nominal model can only be off by the model's
    own error on this step, ||(G_true - G) du|| / ||e1|| (the true robot's trial model along
    the same trial, same gains), plus the linearisation's rest, which we measure as the
    change of the true G between trial 1 and trial 2, ||(G_true(t2) - G_true(t1)) du|| / ||e1||
    (the trapezoid of the two is the secant to second order). With the true robot's G the
    secant prediction must agree to a fifth of that rest plus 2 % of the measured ratio.
    """
    tr = default_motion(two_link)
    model = two_link.nominal(0.2)
    law = make_controller(law_name)
    e1, du, e2, t1, t2 = _first_update(law, two_link, model, tr)
    kp, kd = law.kp, (law.kd if hasattr(law, "kd") else law.loop.kd)
    G = trial_model(closed_loop(Task(tr, model), kp, kd), tr, along=t1)
    true_loop = closed_loop(Task(tr, two_link), kp, kd)
    G_true = trial_model(true_loop, tr, along=t1)
    G_true2 = trial_model(true_loop, tr, along=t2)
    n1 = np.linalg.norm(e1)
    rest = np.linalg.norm(G_true2.apply(du) - G_true.apply(du)) / n1
    secant = np.linalg.norm(e1 + 0.5 * (G_true.apply(du) + G_true2.apply(du))) / n1
    measured = np.linalg.norm(e2) / n1
    predicted = np.linalg.norm(e1 + G.apply(du)) / n1
    predicted_true = np.linalg.norm(e1 + G_true.apply(du)) / n1
    model_error = np.linalg.norm(G_true.apply(du) - G.apply(du)) / n1
    result = check(RigidPlant(two_link), make_controller(law_name), tr, model)
    print(
        f"{law_name}: measured e2/e1 = {measured:.4f}, predicted (nominal G) = {predicted:.4f}, "
        f"predicted (true G) = {predicted_true:.4f}, (true secant) = {secant:.4f}, "
        f"model-error bound {model_error:.4f}, linearisation rest {rest:.4f}; "
        f"check: {result.report()}"
    )
    assert abs(measured - secant) <= 0.2 * rest + 0.02 * measured
    assert abs(measured - predicted) <= model_error + rest


def test_check_verdicts(two_link):
    tr = default_motion(two_link)
    model = two_link.nominal(0.2)
    plant = RigidPlant(two_link)
    no = check(plant, NormOptimal(), tr, model)
    print(no.report())
    assert no.converges and no.norm <= 1.0 + 1e-9 and no.radius <= 1.0 + 1e-9
    grad = check(plant, Gradient(), tr, model)
    print(grad.report())
    assert grad.converges
    # beta far above 2 / ||G||^2: the gradient law's check must say it diverges
    # (without its Q-filter, where the radius is exact: T is self-adjoint, rho = the norm)
    wild = check(plant, Gradient(beta=50.0 / grad_scale(plant, tr, model), qfilter=0), tr, model)
    print(wild.report())
    assert wild.verdict == "diverges" and wild.radius > 1
    neural = check(plant, make_controller("neural"), tr, model)
    print(neural.report())
    assert not neural.checkable and "neural is not checkable: its update" in neural.report()


def grad_scale(plant, tr, model):
    law = Gradient()
    law.reset(Task(tr, model))
    return law.sigma**2 / 1.0


def _limited(robot, fraction, tr=None):
    """The robot with effort limits at ``fraction`` of the peak inverse-dynamics torque."""
    tr = default_motion(robot) if tr is None else tr
    peak = np.max(
        np.abs([robot.inverse_dynamics(tr.q[i], tr.v[i], tr.a[i]) for i in range(tr.steps)]),
        axis=0,
    )
    model = pin.Model(robot.model)
    model.effortLimit = fraction * peak
    return robot.copy_with(model, f"{robot.name} (limited)"), tr


def _first_limited_step(robot, duration, fraction=0.9):
    """Trial 1 of norm-optimal (limits on) on the limited robot and its trial model."""
    tr = default_motion(robot, duration=duration)
    limited, _ = _limited(robot, fraction, tr)
    # s = 1e-4 (the default until it was 1e-5), the step these cross-checks were measured on:
    # at 1e-5 the interior point ends with no command within 1e-9 of a bound ("active" 0).
    law = NormOptimal(limits=True, s=1e-4)
    law.reset(Task(tr, limited.nominal(0.2)))
    t1 = run_trial(RigidPlant(limited), law, tr)
    G = trial_model(law.loop, tr, along=t1)
    return law, G, t1.measured_error[1:], t1.u_feedforward, t1.u_feedback


def _objective(law, G, e, du):
    return float(np.sum(law.Q * (e + G.apply(du)) ** 2) + np.sum(law.W * du**2))


def _command_ratio(law, G, u, fb, du):
    """Max over samples and joints of |predicted total command| / effort limit."""
    return float(np.max(np.abs(u + fb + du + G.feedback_change(du)) / law.effort))


def test_command_lq_without_barrier_is_the_riccati_step(two_link):
    law, G, e, u, fb = _first_limited_step(two_link, 0.3)
    R = 0.1 * law.S
    exact = riccati_step(G, e, u, law.Q, law.S + R, R)
    _, du = CommandLQ(G, law.Q, law.S + R, np.zeros_like(u)).solve(e, R * u, np.zeros_like(u))
    assert np.linalg.norm(du - exact) <= 1e-9 * np.linalg.norm(exact)


def test_interior_point_step_is_the_qp_optimum_osqp_finds(two_link):
    # a 0.3 s motion, small enough for OSQP to solve; limits at 90 % of its own peak torque
    law, G, e, u, fb = _first_limited_step(two_link, 0.3)
    unconstrained = riccati_step(G, e, u, law.Q, law.W, law.R)
    du, info = limited_step(G, e, u, fb, law.Q, law.W, law.R, law.effort)
    ref, ref_info = qp_step(G, e, u, fb, law.Q, law.W, law.R, law.effort, max_iter=20000)
    J, J_ref = _objective(law, G, e, du), _objective(law, G, e, ref)
    print("interior point:", info, "J", J, "| OSQP:", ref_info, "J", J_ref)
    assert _command_ratio(law, G, u, fb, unconstrained) > 1.0  # the limits bind here
    assert info["converged"] and info["iterations"] <= 30 and info["active"] > 0
    assert _command_ratio(law, G, u, fb, du) <= 1.0 + 1e-9
    assert ref_info["status"] == "solved"
    assert abs(J - J_ref) <= 1e-5 * J_ref
    assert np.linalg.norm(du - ref) <= 1e-2 * np.linalg.norm(ref)


def test_interior_point_converges_on_a_whole_trial_where_osqp_stops(two_link):
    law, G, e, u, fb = _first_limited_step(two_link, 2.0)
    du, info = limited_step(G, e, u, fb, law.Q, law.W, law.R, law.effort)
    print("2 s, 2000 samples:", info)
    assert info["converged"] and info["iterations"] <= 30
    assert _command_ratio(law, G, u, fb, du) <= 1.0 + 1e-9


@pytest.mark.slow
def test_limits_never_command_outside_the_effort_limits_and_reach_the_best(two_link):
    """Two-link at 90 % of the torque its motion needs: norm-optimal within the limits falls
    to the constrained optimum; pd-feedforward saturates every trial.

    The best the limits allow, on the law's model along the last trial: the effort-limited
    step with S almost zero (s = 1e-8: min ||e + G du|| over the box alone) predicts no
    further fall, while the unconstrained optimum, which would fall far lower, needs
    commands outside the limits.
    """
    robot, tr = _limited(two_link, 0.9)
    model = robot.nominal(0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ReplearnWarning)  # no unconverged step
        h = learn(RigidPlant(robot), NormOptimal(limits=True), tr, model, trials=6)
    effort = robot.limits.effort
    ratio = [float(np.max(np.abs(t.u_feedback + t.u_feedforward) / effort)) for t in h.trials]
    rms = _rms(h)
    print("norm-optimal, limits: RMS", rms, "max |command| / limit", ratio)
    # the plant's clip at the limits changes the command by rounding at most (it counts the
    # samples where fb + ff lands one ulp beyond the bound the law clipped it to)
    print("steps the plant clipped:", [t.saturated_steps for t in h.trials])
    print("QP per step:", [s.figures for s in h.summaries[1:]])
    assert max(ratio) <= 1.0 + 1e-12
    for t in h.trials:
        assert np.max(np.abs(t.u - (t.u_feedback + t.u_feedforward))) <= 1e-9 * effort.max()
    assert np.all(np.diff(rms) <= 1e-6 * rms[1:])
    assert rms[-1] < 0.9 * rms[0]
    # the best the limits allow
    last = h.trials[-1]
    law = NormOptimal(limits=True, s=1e-8)
    law.reset(Task(tr, model))
    G = trial_model(law.loop, tr, along=last)
    e, u, fb = last.measured_error[1:], last.u_feedforward, last.u_feedback
    best, info = limited_step(G, e, u, fb, law.Q, law.W, law.R, law.effort)
    free = riccati_step(G, e, u, law.Q, law.W, law.R)
    rms_best = float(np.sqrt(np.mean((e + G.apply(best)) ** 2)))
    rms_free = float(np.sqrt(np.mean((e + G.apply(free)) ** 2)))
    print(
        f"last trial {rms[-1]:.4e}; constrained optimum on its model {rms_best:.4e} "
        f"({info}); unconstrained {rms_free:.4e} at {_command_ratio(law, G, u, fb, free):.2f} "
        "x the limit"
    )
    assert info["converged"]
    assert rms_best >= 0.99 * rms[-1]
    assert rms_free < 0.5 * rms[-1] and _command_ratio(law, G, u, fb, free) > 1.05
    # pd-feedforward on the same robot clips every trial and tracks worse
    pdff = learn(RigidPlant(robot), PDFeedforward(), tr, model, trials=6)
    clipped = [t.saturated_steps for t in pdff.trials]
    print("pd-feedforward: RMS", _rms(pdff), "steps clipped", clipped)
    assert min(clipped) > 0.25 * tr.steps
    assert np.all(_rms(pdff) > rms[-1])


@pytest.mark.slow
def test_limits_on_the_panda(panda):
    """Panda, 1 s, every joint limited to 90 % of its peak inverse-dynamics torque.

    Measured: norm-optimal 0.116, 0.0238, 0.0189, 0.01874, 0.0187 rad, max |command| / limit
    1.0 in every trial (20-24 interior-point iterations a step); pd-feedforward 0.346 ->
    0.109 rad, clipped in 890-979 of 1000 steps, asking up to 105x the limit.
    """
    limited, tr = _limited(panda, 0.9, default_motion(panda, duration=1.0))
    model = limited.nominal(0.2)
    effort = limited.limits.effort
    with warnings.catch_warnings():
        warnings.simplefilter("error", ReplearnWarning)  # no unconverged step
        h = learn(RigidPlant(limited), NormOptimal(limits=True), tr, model, trials=5)
    rms = _rms(h)
    asked = [float(np.max(np.abs(t.u_feedback + t.u_feedforward) / effort)) for t in h.trials]
    print("Panda norm-optimal, limits: RMS", rms, "max |command| / limit", asked)
    assert max(asked) <= 1.0 + 1e-12
    assert np.all(np.diff(rms) <= 1e-6 * rms[1:])
    assert rms[-1] < 0.2 * rms[0]
    pdff = learn(RigidPlant(limited), PDFeedforward(), tr, model, trials=5)
    clipped = [t.saturated_steps for t in pdff.trials]
    print("pd-feedforward: RMS", _rms(pdff), "steps clipped", clipped)
    assert min(clipped) > 0.5 * tr.steps
    assert np.all(_rms(pdff) > 2 * rms[-1])


def test_gauss_newton_steps_on_the_model_take_the_first_step_s_nonlinearity_out():
    """Kinova, 1 s: trial 2 with one linear step and with two steps on the fitted model.

    From trial 3 on the model's own prediction of the next trial (e_k + y(u + du) - y(u))
    is what the robot does, to 1 %.
    """
    robot = load_robot("kinova")
    tr = default_motion(robot, duration=1.0)
    out = {}
    for steps in (1, 2):
        law = NormOptimal(model_steps=steps)
        h = learn(RigidPlant(robot), law, tr, robot.nominal(0.2), trials=4)
        out[steps] = h
    rms = {k: np.array([t.metrics()["rms_error"] for t in h.trials]) for k, h in out.items()}
    print("Kinova RMS, one step:", rms[1], "two:", rms[2])
    assert rms[2][1] < 0.1 * rms[1][1]
    for t in out[2].trials[2:]:
        measured = np.sqrt(np.mean(t.measured_error[1:] ** 2))
        assert abs(t.record.predicted_rms_next - measured) <= 0.01 * measured


def test_predicted_beside_measured_over_ten_trials(two_link):
    """The check's bound and each law's measured e_{k+1}/e_k over 10 trials (two-link, 20 %).

    Where the check says monotone (norm < 1) no measured ratio exceeds the norm; norm-optimal's
    own prediction of each next trial is the measured one to 1 %; pd-feedforward's radius is
    exactly 1 and its ratios climb towards it, not every trial (examples/predicted_vs_measured.py
    prints the table, docs/readings.md discusses it).
    """
    tr = default_motion(two_link, duration=1.0)
    model = two_link.nominal(0.2)
    for name in ("pd-feedforward", "arimoto-pd", "norm-optimal"):
        printed = {"qfilter": 0.0} if name == "pd-feedforward" else {}  # as printed
        result = check(RigidPlant(two_link), make_controller(name, **printed), tr, model)
        law = make_controller(name, **printed)
        h = learn(RigidPlant(two_link), law, tr, model, trials=10, supervise=False)
        rms = _rms(h)
        ratios = rms[1:] / rms[:-1]
        print(f"{name}: norm {result.norm:.4f} radius {result.radius:.4f}; measured", ratios)
        assert np.all(ratios < 1.0)
        if result.norm < 1.0:
            assert np.all(ratios <= result.norm)
        if name == "pd-feedforward":
            assert result.radius == pytest.approx(1.0, abs=1e-9)
            assert ratios[-1] > max(0.8, ratios[0])  # towards the radius
        if name == "norm-optimal":
            own = np.array([t.record.predicted_rms_next / t.record.rms_this for t in h.trials[1:]])
            assert np.allclose(own, ratios, rtol=0.01)


def test_kept_trial_model_and_skipped_refinement_leave_the_trials_as_they_were(
    two_link, monkeypatch
):
    """The update keeps the last trial model where it still holds and skips the Gauss-Newton
    step where it would barely change du; the trials are those of relinearising and refining
    at every update, to 1e-5, with fewer linearisations."""
    import replearn.analysis.trial_model as trial_model_module
    import replearn.controllers.norm_optimal as module

    tr = default_motion(two_link, duration=1.0)
    calls = {"linearise": 0}
    linearise = module.linearise

    def counted(*args, **kwargs):
        calls["linearise"] += 1
        return linearise(*args, **kwargs)

    monkeypatch.setattr(module, "linearise", counted)
    rms, count = {}, {}
    for name, reuse, refine in (("every update", 0.0, 0.0), ("default", None, None)):
        if reuse is not None:
            monkeypatch.setattr(trial_model_module, "REUSE_TOLERANCE", reuse)
            monkeypatch.setattr(module, "REFINE_TOLERANCE", refine)
        else:
            monkeypatch.undo()
            monkeypatch.setattr(module, "linearise", counted)
        calls["linearise"] = 0
        h = learn(RigidPlant(two_link), NormOptimal(), tr, two_link.nominal(0.2), trials=5)
        rms[name], count[name] = _rms(h), calls["linearise"]
    print("RMS", rms, "linearisations", count)
    assert np.allclose(rms["default"], rms["every update"], rtol=1e-5, atol=0)
    assert count["default"] < count["every update"]
