"""Default gains that converge on any robot: the issue's runs, each with its cause checked
on the nominal model (the long runs are slow-marked)."""

import warnings

import numpy as np
import pytest

from replearn import run
from replearn.errors import ReplearnWarning
from replearn.model.loading import load_robot
from replearn.plants.flexible import FlexiblePlant
from replearn.runs.history import RunStatus
from replearn.scenarios.flexible import flexible_plant


def _quiet(robot, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ReplearnWarning)
        return run(robot, **kw)


# --- flexible joints too stiff for one RK4 step --------------------------------------


def test_a_spring_mode_too_fast_for_dt_is_integrated_in_parts():
    xarm = load_robot("xarm7")
    with pytest.warns(ReplearnWarning, match="integrated in 3 parts"):
        plant = flexible_plant(xarm, "3000,0.05")
    assert plant.fastest_frequency() * 1e-3 > 2.8  # one RK4 step is unstable
    assert plant.substeps(1e-3) == 3
    assert plant.substeps(2e-4) == 1
    # a plant within RK4's bound is integrated as before (the ch. 6 arm)
    ch10 = load_robot("two_link_ch10")
    assert FlexiblePlant(ch10, 3000.0, 0.05).substeps(1e-3) == 1


def test_the_xarm7_on_stiff_springs_runs_with_pd():
    # diverged at t = 7 ms under PD alone before the step was split (the plant, not the law)
    h = _quiet("xarm7", flexible="3000,0.05", controller="pd", trials=1, duration=0.2)
    assert h.status is RunStatus.COMPLETE
    assert h.series("rms_error")[0] < 0.1  # PD alone: about 0.05 rad


@pytest.mark.slow
@pytest.mark.parametrize(
    ("robot", "flexible"), [("xarm7", "3000,0.05"), ("kinova", "3000,0.05"), ("panda", "1e4,0.1")]
)
def test_flexible_adaptive_with_default_options_is_helped_by_carried_estimates(robot, flexible):
    # the default motor target q_d + K^-1 Y1 theta1 ('deflected'); the thesis's q_d left the
    # carried estimates unrewarded: on the xArm7 trial 5 was 3.5 times trial 1
    kw = dict(flexible=flexible, controller="flexible-adaptive", model_error=0.2, trials=5)
    h = _quiet(robot, gains={"carry_estimates": True}, **kw)
    rms = h.series("rms_error")
    assert h.status is RunStatus.COMPLETE
    assert np.all(np.isfinite(rms))
    assert rms[4] < rms[0]
    # without carrying, every trial is trial 1, which the default target also tracks better
    fresh = _quiet(robot, trials=1, **{k: v for k, v in kw.items() if k != "trials"})
    thesis = _quiet(
        robot, gains={"motor_reference": "link"}, trials=1,
        **{k: v for k, v in kw.items() if k != "trials"},
    )  # fmt: skip
    assert fresh.series("rms_error")[0] == rms[0]
    assert rms[0] < thesis.series("rms_error")[0]


# --- high-gain: the sampled loop's margin on a coupled arm -----------------------------


def _law_after_reset(robot, controller, **gains):
    from replearn.controllers.base import Task
    from replearn.runs.api import build, config_of

    b = build(config_of(robot, controller=controller, gains=gains))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ReplearnWarning)
        b.law.reset(Task(b.reference, b.nominal, None))
    return b.law, [str(w.message) for w in caught]


def test_high_gain_lowers_its_default_alpha_only_where_the_sampled_loop_needs_it():
    law, said = _law_after_reset("xarm7", "high-gain")
    assert law.alpha_used < 1.5
    assert any("default alpha lowered" in s for s in said)
    assert law.condition < 1.0  # the loop it runs is stable on the nominal model
    for robot in ("panda", "two_link_ch8"):  # the ch. 2 arms keep alpha = 2
        law, said = _law_after_reset(robot, "high-gain")
        assert law.alpha_used == 2.0 and not any("lowered" in s for s in said)


def test_high_gain_keeps_an_alpha_the_user_gave():
    law, said = _law_after_reset("xarm7", "high-gain", alpha=1.9)
    assert law.alpha_used == 1.9 and not any("lowered" in s for s in said)


@pytest.mark.slow
def test_high_gain_converges_on_the_xarm7_with_default_gains():
    rms = _quiet("xarm7", controller="high-gain", trials=10).series("rms_error")
    assert rms[9] <= 0.1 * rms[0]


# --- sadegh: the default bandwidth is raised where gravity stiffens a joint ---------------


def test_sadegh_slow_contraction_of_the_default_gains():
    from replearn.controllers.sadegh import CONTRACTION, slow_contraction

    w, inertia = 10.0, np.array([2.0, 0.01])
    kd = kl = w * inertia
    kp, lam = 0.5 * w**2 * inertia, np.full(2, 0.5 * w)
    # without gravity 2/3 a trial; with gravity as stiff as K_p, 3/4 (the default's bound)
    assert np.allclose(slow_contraction(kd, kp, kl, lam, np.zeros(2)), 2.0 / 3.0)
    assert np.allclose(slow_contraction(kd, kp, kl, lam, kp), CONTRACTION)
    assert np.all(slow_contraction(kd, kp, kl, lam, 2 * kp) > CONTRACTION)
    assert np.all(slow_contraction(kd, kp, kl, lam, -kp) < 2.0 / 3.0)


def _sadegh_contraction(law, task):
    from replearn.controllers.sadegh import slow_contraction
    from replearn.model.gains import gravity_stiffness_along

    k_g = gravity_stiffness_along(task.model, task.trajectory.q)
    return slow_contraction(law.kd, law.kp, law.kl, law.lam, k_g)


@pytest.mark.parametrize("robot", ["xarm7", "panda", "ur5", "kinova", "two_link_ch8"])
def test_sadegh_raises_its_bandwidth_only_where_gravity_stiffens_a_joint_more_than_kp(robot):
    from replearn.controllers.base import Task
    from replearn.controllers.sadegh import BASE_BANDWIDTH, CONTRACTION
    from replearn.runs.api import build, config_of

    b = build(config_of(robot, controller="sadegh", model_error=0.2))
    task = Task(b.reference, b.nominal, None)
    law = b.law
    law.reset(task)
    at_base = make_sadegh(bandwidth=BASE_BANDWIDTH)
    at_base.reset(task)
    before = _sadegh_contraction(at_base, task)
    if np.max(before) <= CONTRACTION:  # the ch. 2 arms and the Kinova: the gains of before
        assert law.bandwidth_used == BASE_BANDWIDTH
        assert np.array_equal(law.kd, at_base.kd) and np.array_equal(law.kp, at_base.kp)
    else:  # the xArm7's wrist joint 6
        assert law.bandwidth_used > BASE_BANDWIDTH
        assert np.max(_sadegh_contraction(law, task)) <= CONTRACTION + 1e-9
    assert law.condition < 1.0
    assert (robot == "xarm7") == (law.bandwidth_used > BASE_BANDWIDTH)


def make_sadegh(**options):
    from replearn.controllers.registry import make_controller

    return make_controller("sadegh", **options)


def test_sadegh_keeps_a_bandwidth_the_user_gave():
    law, _ = _law_after_reset("xarm7", "sadegh", bandwidth=10.0)
    assert law.bandwidth_used == 10.0


@pytest.mark.slow
def test_sadegh_on_the_xarm7_reaches_ten_percent_with_default_gains():
    # 10 rad/s everywhere ended at 0.119 of trial 1, the wrist joint 6 (gravity stiffness
    # 1.7 K_p) learning 0.79 a trial; the raised default keeps the sampled loop's margin.
    with warnings.catch_warnings():
        warnings.simplefilter("error", ReplearnWarning)
        rms = run("xarm7", controller="sadegh", trials=10, model_error=0.2).series("rms_error")
    assert rms[9] <= 0.1 * rms[0]


# --- constrained on the Z1: the force memory ---------------------------------------------


@pytest.mark.slow
def test_constrained_force_error_on_the_z1_falls_below_fifteen_percent():
    h = _quiet("z1", controller="constrained", constraint="plane:z=0.15", force=10.0, trials=10)
    f = h.series("mean_abs_force_error")
    assert f[9] <= 0.15 * f[0]
