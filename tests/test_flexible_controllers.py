"""The ch. 6 laws: their terms against Pinocchio, the Lyapunov identities of the proofs,
options, carried estimates, and `replearn run --flexible`."""

import copy
import dataclasses
import json

import numpy as np
import pytest

from replearn.cli import main
from replearn.controllers.base import Task
from replearn.controllers.flexible_adaptive import (
    FlexibleAdaptive,
    default_gammas,
    estimates_of,
    parameter_names,
    select_parameters,
)
from replearn.controllers.flexible_common import link_regressor, link_torque
from replearn.controllers.flexible_nonsingular import FlexibleNonsingular, SlidingWindow
from replearn.controllers.flexible_singular import FlexibleSingular
from replearn.controllers.registry import controller_classes
from replearn.core.trial import LawRecord
from replearn.errors import ReplearnError
from replearn.model.loading import load_robot
from replearn.motion.trajectory import default_motion, thesis_trajectory
from replearn.plants.base import Measurement
from replearn.plants.flexible import FlexibleJoints, FlexiblePlant
from replearn.runs.loop import learn


@pytest.fixture(scope="module")
def arm():
    return load_robot("two_link_ch10")


def _random_measurement(robot, rng, spread=0.3):
    n = robot.dof
    q = robot.reference + spread * rng.standard_normal(n)
    return Measurement(
        q,
        rng.standard_normal(n),
        motor_q=q + 0.01 * rng.standard_normal(n),
        motor_v=rng.standard_normal(n),
    )


def test_link_term_is_M_v1dot_plus_C_v1_plus_g(panda):
    rng = np.random.default_rng(3)
    q = panda.reference + 0.3 * rng.standard_normal(7)
    v, v1, a1 = (rng.standard_normal(7) for _ in range(3))
    expected = panda.mass_matrix(q) @ a1 + panda.coriolis_matrix(q, v) @ v1 + panda.gravity(q)
    assert np.allclose(link_torque(panda, q, v, v1, a1), expected, atol=1e-9)
    Y = link_regressor(panda, q, v, v1, a1)
    assert Y.shape == (7, 70)
    assert np.allclose(Y @ panda.parameters, expected, atol=1e-9)


def test_sliding_window_integrates_the_last_delta():
    w = SlidingWindow(samples=4, dof=1, dt=0.5)
    out = [w.push(np.array([x])) for x in (1.0, 1.0, 1.0, 1.0, 3.0, 3.0)]
    integrals = [float(i[0]) for i, _ in out]
    rates = [float(r[0]) for _, r in out]
    # int over the last 4 samples of 0.5 s: grows while filling, then slides.
    assert integrals == [0.5, 1.0, 1.5, 2.0, 3.0, 4.0]
    # (6.23): |r1(t)| while t <= delta, then |r1(t)| - |r1(t - delta)|.
    assert rates == [1.0, 1.0, 1.0, 1.0, 2.0, 2.0]


def _task(robot, K, J, steps_from=None):
    motion = default_motion(robot, 0.2)
    return Task(motion, robot, FlexibleJoints(np.full(robot.dof, K), np.full(robot.dof, J)))


def test_nonsingular_law_makes_V_dot_minus_kd_r_eps_squared(arm):
    """(6.28) with (6.29) and (6.25): V' = -r_eps' Kd r_eps (6.33) at every sample."""
    K, J = np.array([900.0, 1100.0]), np.array([0.1, 0.07])
    law = FlexibleNonsingular()
    law.reset(_task(arm, K, J))
    law.start_trial(1)
    rng = np.random.default_rng(0)
    for i in range(5):
        y = _random_measurement(arm, rng)
        s = copy.deepcopy(law).signals(i, y)
        fb, ff = law.command(i, y)
        u = fb + ff
        link = link_torque(arm, y.q, y.v, s.v1, s.a1)
        qbar = y.q - y.motor_q
        v_dot = -s.r1 @ (K * qbar + link) + s.r_eps @ (u + K * qbar - J * s.a_eps)
        assert v_dot == pytest.approx(-s.r_eps @ (law.kd * s.r_eps), rel=1e-9, abs=1e-9)


def test_adaptive_law_makes_V_dot_minus_kd_r_eps_squared(arm):
    """(6.42) with (6.38)-(6.40): the parameter terms cancel, V' = -r_eps' Kd r_eps (6.45)."""
    true = arm
    model = load_robot("two_link_ch10_nominal")
    K, J = np.array([1000.0, 1000.0]), np.array([0.1, 0.1])
    law = FlexibleAdaptive(gamma1=0.01, gamma2=0.02, gamma3=500.0)
    law.reset(_task(model, 1.2 * K, 1.25 * J))
    law.start_trial(1)
    theta_true = true.parameters
    rng = np.random.default_rng(5)
    dt = law.task.dt
    for i in range(5):
        y = _random_measurement(true, rng)
        before = tuple(x.copy() for x in law.estimates)
        s = copy.deepcopy(law).signals(i, y)
        fb, ff = law.command(i, y)
        u = fb + ff
        after = law.estimates
        rates = [(b - a) / dt for a, b in zip(before, after, strict=True)]
        Y1 = link_regressor(model, y.q, y.v, s.v1, s.a1)
        qbar = y.q - y.motor_q
        v_dot = -s.r1 @ (Y1 @ theta_true + K * qbar) + s.r_eps @ (u + K * qbar - J * s.a_eps)
        errors = (before[0] - theta_true[law.free], before[1] - J, before[2] - K)
        gammas = (law.gamma1, law.gamma2, law.gamma3)
        v_dot += sum(float(e @ (r / g)) for e, r, g in zip(errors, rates, gammas, strict=True))
        assert v_dot == pytest.approx(-s.r_eps @ (law.kd * s.r_eps), rel=1e-7, abs=1e-7)


def test_singular_law_meets_6_14(arm):
    """r2' du = r1' Y1 theta1 + qbar'' K (qbar - qbar') with lambda1 = lambda2."""
    K, J = np.array([1000.0, 800.0]), np.array([0.1, 0.2])
    law = FlexibleSingular()
    law.reset(_task(arm, K, J))
    rng = np.random.default_rng(2)
    tr = law.task.trajectory
    lam = law.lam
    for i in range(3):
        y = _random_measurement(arm, rng)
        fb, _ = law.command(i, y)
        r1 = y.v - tr.v[i] + lam * (y.q - tr.q[i])
        r2 = y.motor_v - tr.v[i] + lam * (y.motor_q - tr.q[i])
        du = fb + law.kd * r2
        v1 = tr.v[i] - lam * (y.q - tr.q[i])
        a1 = tr.a[i] - lam * (y.v - tr.v[i])
        qbar, qbar_v = y.q - y.motor_q, y.v - y.motor_v
        s = r1 @ link_torque(arm, y.q, y.v, v1, a1) + qbar_v @ (K * (qbar - qbar_v))
        assert r2 @ du == pytest.approx(s, rel=1e-9)


def test_the_three_laws_are_registered_for_flexible_plants():
    classes = controller_classes()
    for name in ("flexible-singular", "flexible-nonsingular", "flexible-adaptive"):
        assert classes[name].plants == (FlexiblePlant,)


def test_joint_knowledge_from_options_then_info(arm):
    law = FlexibleNonsingular(stiffness=[500.0, 600.0])
    law.reset(_task(arm, 1000.0, 0.1))
    assert np.array_equal(law.stiffness, [500, 600]) and np.array_equal(
        law.motor_inertia, [0.1, 0.1]
    )
    with pytest.raises(ReplearnError, match="--gain stiffness"):
        FlexibleAdaptive().reset(Task(default_motion(arm, 0.2), arm))


def test_options_are_validated(arm):
    with pytest.raises(ReplearnError, match="delta"):
        FlexibleNonsingular(delta=0)
    with pytest.raises(ReplearnError, match="yes/no"):
        FlexibleAdaptive(carry_estimates="maybe")
    assert FlexibleAdaptive(carry_estimates="true").options.carry_estimates is True
    assert FlexibleAdaptive(carry_estimates=0.0).options.carry_estimates is False
    with pytest.raises(ReplearnError, match="unknown link parameter"):
        select_parameters(arm, "joint1.Izz,joint9.m")
    assert list(select_parameters(arm, "joint2.mcx:joint1.Izz")) == [11, 9]
    assert len(parameter_names(arm)) == arm.parameters.size == 20
    with pytest.raises(ReplearnError, match="gamma2"):
        FlexibleAdaptive(gamma2=[1, 2, 3]).reset(_task(arm, 1000.0, 0.1))


def test_default_gammas_are_positive_and_finite(panda):
    motion = default_motion(panda)
    g1, g2, g3 = default_gammas(panda, motion, np.arange(70), np.full(7, 0.3), np.full(7, 1e4), 1.0)
    for g in (g1, g2, g3):
        assert np.all(np.isfinite(g)) and np.all(g > 0)


def _flexible_arm_run(arm, carry, trials=3):
    plant = FlexiblePlant(arm, 1000.0, 0.1)
    law = FlexibleAdaptive(carry_estimates=carry)
    info = FlexibleJoints(np.full(2, 1200.0), np.full(2, 0.125))
    motion = thesis_trajectory("ch10", duration=0.5)
    nominal = load_robot("two_link_ch10_nominal")
    return learn(plant, law, motion, nominal, trials=trials, knowledge=info, keep="all")


def test_carried_estimates_start_the_next_trial(arm):
    carried = _flexible_arm_run(arm, True)
    for before, after in zip(carried.trials, carried.trials[1:], strict=False):
        end = estimates_of(before)
        start = estimates_of(after)
        for key in ("theta1", "J", "K"):
            assert np.array_equal(getattr(end, key)[-1], getattr(start, key)[0])
        assert after.record.figures["estimates_carried"] is True
        assert before.record.figures["estimate_K"] == end.K[-1].tolist()
    fresh = _flexible_arm_run(arm, False, trials=2)
    a, b = (estimates_of(t) for t in fresh.trials)
    assert np.array_equal(a.K[0], b.K[0]) and not np.array_equal(a.K[-1], b.K[0])
    assert fresh.series("rms_error")[0] == fresh.series("rms_error")[1]
    # over time, one row per sample, in what the law recorded of the trial
    est = estimates_of(carried[0])
    assert est.K.shape == (carried[0].t.size, 2) and est.theta1.shape[1] == 20
    with pytest.raises(ReplearnError, match="not run by flexible-adaptive"):
        estimates_of(dataclasses.replace(carried[0], record=LawRecord()))


def test_run_flexible_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "run.json"
    code = main(
        [
            "run", "two_link_ch10", "--flexible", "1000,0.1", "--controller", "flexible-adaptive",
            "--gain", "stiffness=1200", "--gain", "motor_inertia=0.125",
            "--gain", "carry_estimates=true", "--trials", "2", "--duration", "0.3",
            "--json", str(out), "--quiet",
        ]
    )  # fmt: skip
    assert code == 0
    data = json.loads(out.read_text())
    resolved = data["resolved"]
    assert resolved["plant"] == "flexible" and resolved["controller"] == "flexible-adaptive"
    assert len(data["trials"][1]["estimate_K"]) == 2 and data["trials"][1]["estimates_carried"]
    for law in ("flexible-nonsingular", "flexible-singular"):
        code = main(
            [
                "run", "one_link_ch6", "--flexible", "50,0.004", "--controller", law,
                "--gain", "stiffness=50", "--gain", "motor_inertia=0.004",
                "--trials", "1", "--duration", "0.2", "--quiet",
            ]
        )  # fmt: skip
        assert code == 0
    capsys.readouterr()
    # a law made for another plant is refused with its reason (pd runs: through the adapter)
    assert main(["run", "two_link_ch10", "--flexible", "1000", "--controller", "constrained"]) == 2
    assert "constraint" in capsys.readouterr().err
