"""The two-operational-modes law (4.11)-(4.27) and its single-mode relative."""

import numpy as np
import pytest

from replearn.controllers.base import Task
from replearn.controllers.pd_feedforward import PDFeedforward
from replearn.controllers.registry import make_controller
from replearn.controllers.two_mode import TwoMode, TwoModeSingle
from replearn.errors import ReplearnError
from replearn.model.loading import load_robot
from replearn.model.planar_arm import planar_arm
from replearn.motion.trajectory import thesis_trajectory
from replearn.plants.base import Measurement
from replearn.plants.rigid import RigidPlant
from replearn.runs.api import run
from replearn.runs.loop import learn

G = 9.81


@pytest.fixture(scope="module")
def arm():
    return load_robot("two_link_ch4")


@pytest.fixture(scope="module")
def short():
    return thesis_trajectory("ch4", duration=0.5)


def closed_form_S(q, dq, v, dv, m1=2.5, m2=2.0, length=0.5):
    """M v' + C v + g of the two-link arm of rods from docs/cases.md, C by Christoffel symbols."""
    l = length  # noqa: E741 (the thesis's name)
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M = np.array(
        [
            [m1 * l**2 / 3 + m2 * l**2 * (4 / 3 + c2), m2 * l**2 * (1 / 3 + c2 / 2)],
            [m2 * l**2 * (1 / 3 + c2 / 2), m2 * l**2 / 3],
        ]
    )
    a = m2 * l**2 * s2 / 2
    C = np.array([[-a * dq[1], -a * (dq[0] + dq[1])], [a * dq[0], 0.0]])
    g = np.array(
        [
            (m1 / 2 + m2) * G * l * np.cos(q[0]) + m2 * G * l * np.cos(q[0] + q[1]) / 2,
            m2 * G * l * np.cos(q[0] + q[1]) / 2,
        ]
    )
    return M @ dv + C @ v + g


def test_command_is_the_law_of_4_24_to_4_27(arm, short):
    law = TwoMode(kp=[3.0, 2.0], kl=[5.0, 1.0], lam=[4.0, 6.0], beta=[7.0, 9.0])
    law.reset(Task(short, arm))  # the true arm as model: compare with the closed form
    law.start_trial(1)
    i = 100
    e, de = np.array([0.03, -0.02]), np.array([-0.1, 0.2])
    y = Measurement(short.q[i] + e, short.v[i] + de)
    fb, ff = law.command(i, y)
    lam = np.array([4.0, 6.0])
    v, dv = short.v[i] - lam * e, short.a[i] - lam * de  # (4.11)
    r = de + lam * e  # (4.12)
    S0 = closed_form_S(y.q, y.v, v, dv)  # (4.26) at the measured state
    assert ff == pytest.approx(S0, rel=1e-10)
    kp, kl, beta = np.array([3.0, 2.0]), np.array([5.0, 1.0]), np.array([7.0, 9.0])
    # u = S_hat_1 - kp r - beta r |e|^2, S_hat_1 = S_hat_0 - K_L r
    u = (S0 - kl * r) - kp * r - beta * r * (e @ e)
    assert fb + ff == pytest.approx(u, rel=1e-10)


def test_memory_is_updated_within_the_trial_and_carried_to_the_next(arm, short):
    """(4.27) as printed (qfilter=0)."""
    model = arm.nominal(0.2)
    law = TwoMode(qfilter=0)
    history = learn(RigidPlant(arm), law, short, model, trials=3, keep="all")
    lam, kl = law.lam, law.kl
    for k in (1, 2):
        trial, nxt = history[k - 1], history[k]
        r = (trial.v_measured - short.v)[:-1] + lam * (trial.q_measured - short.q)[:-1]
        # S_hat_k(t) = S_hat_{k-1}(t) - K_L r_k(t), with S_hat_{k-1} the feedforward applied
        assert trial.record.S_hat == pytest.approx(trial.u_feedforward - kl * r, abs=1e-12)
        # the next trial's feedforward is exactly this trial's S_hat, sample by sample
        assert nxt.u_feedforward == pytest.approx(trial.record.S_hat, abs=1e-12)
    assert history.series("rms_error")[2] < history.series("rms_error")[0]


def test_by_default_the_step_carried_to_the_next_trial_is_q_filtered(arm, short):
    """S_hat_k = S_hat_{k-1} + Q(-K_L r_k): the default Q-filter acts between the trials."""
    law = TwoMode()
    history = learn(RigidPlant(arm), law, short, arm.nominal(0.2), trials=2)
    trial, nxt = history[0], history[1]
    assert law.qfilter is not None
    step = trial.record.S_hat - trial.u_feedforward  # -K_L r_1, within the trial
    assert nxt.u_feedforward == pytest.approx(trial.u_feedforward + law.qfilter(step), abs=1e-12)
    assert not np.allclose(nxt.u_feedforward, trial.record.S_hat, atol=1e-9)


def test_commands_obey_the_iterative_law_4_48(arm, short):
    """u_k = u_{k-1} - kp (r_k - r_{k-1}) - K_L r_k - (f_k - f_{k-1}), as printed (qfilter=0)."""
    law = TwoMode(qfilter=0)
    history = learn(RigidPlant(arm), law, short, arm.nominal(0.2), trials=2)

    def r_and_f(trial):
        e = (trial.q_measured - short.q)[:-1]
        r = (trial.v_measured - short.v)[:-1] + law.lam * e
        return r, law.beta * r * np.sum(e**2, axis=1, keepdims=True)

    (r1, f1), (r2, f2) = r_and_f(history[0]), r_and_f(history[1])
    u1 = history[0].u_feedback + history[0].u_feedforward
    u2 = history[1].u_feedback + history[1].u_feedforward
    assert u2 == pytest.approx(u1 - law.kp * (r2 - r1) - law.kl * r2 - (f2 - f1), abs=1e-9)


def test_single_mode_repeats_its_first_trial(arm, short):
    law = TwoModeSingle()
    history = learn(RigidPlant(arm), law, short, arm.nominal(0.2), trials=3)
    first, last = history[0], history[2]
    assert last.u_feedforward == pytest.approx(first.u_feedforward, abs=1e-12)
    assert last.q == pytest.approx(first.q, abs=1e-12)
    # and it is the two-mode law's first trial
    two = learn(RigidPlant(arm), TwoMode(), short, arm.nominal(0.2), trials=1)
    assert two[0].q == pytest.approx(first.q, abs=1e-12)


def test_from_zero_without_the_robust_term_it_is_pd_feedforward(arm, short):
    """With S_hat_0 = 0 and beta = 0 the law is (2.16)-(2.20) with beta_PD = K_L/(kp + K_L)."""
    # (2.20) has one beta for all joints: K_L = kp on every joint gives beta_PD = 1/2.
    kp, lam = np.array([2.0, 1.0]), np.array([5.0, 4.0])
    kl = kp.copy()
    K = kp + kl
    two = learn(
        RigidPlant(arm),
        TwoMode(kp=kp, kl=kl, lam=lam, beta=0.0, start="zero", qfilter=0),
        short,
        arm.nominal(0.2),
        trials=3,
    )
    pdff = learn(
        RigidPlant(arm),
        PDFeedforward(kp=K * lam, kd=K, beta=0.5, start="zero", qfilter=0),
        short,
        arm.nominal(0.2),
        trials=3,
    )
    for a, b in zip(two, pdff, strict=True):
        assert a.u == pytest.approx(b.u, abs=1e-9)
        assert a.q == pytest.approx(b.q, abs=1e-12)


def test_default_gains_scale_with_the_inertia(short):
    light = planar_arm([2.5, 2.0], [0.5, 0.5])
    heavy = planar_arm([5.0, 4.0], [0.5, 0.5])
    a, b = TwoMode(), TwoMode()
    a.reset(Task(short, light))
    b.reset(Task(short, heavy))
    assert b.kp == pytest.approx(2 * a.kp)
    assert b.kl == pytest.approx(2 * a.kl)
    assert b.beta == pytest.approx(2 * a.beta)
    assert b.lam == pytest.approx(a.lam)
    assert np.all(a.kp > 0) and a.kp[0] > a.kp[1]  # joint 1 carries joint 2


@pytest.mark.parametrize(
    "options, words",
    [
        ({"kp": [1.0, 2.0, 3.0]}, "one value per joint"),
        ({"kl": 0.0}, "kl must be > 0"),
        ({"lam": -1.0}, "lam must be > 0"),
        ({"beta": -1.0}, "beta must be >= 0"),
        ({"kp": float("nan")}, "kp must be finite"),
    ],
)
def test_bad_gains_are_refused_with_a_reason(arm, short, options, words):
    # Bad values are refused where the options are made; a wrong length at reset.
    with pytest.raises(ReplearnError, match=words):
        TwoMode(**options).reset(Task(short, arm))


@pytest.mark.parametrize(
    "options, words",
    [({"start": "nominal"}, "start is one of"), ({"bandwidth": 0}, "bandwidth")],
)
def test_bad_options_are_refused_at_once(options, words):
    with pytest.raises(ReplearnError, match=words):
        make_controller("two-mode", **options)


@pytest.mark.parametrize("start", ["model", "desired", "zero"])
def test_every_start_learns(arm, short, start):
    h = learn(RigidPlant(arm), TwoMode(start=start), short, arm.nominal(0.2), trials=4)
    e = h.series("rms_error")
    assert np.all(np.diff(e) < 0)


@pytest.mark.parametrize("robot", ["panda", "ur5", "kinova", "z1", "two_link_ch8"])
def test_runs_on_any_robot_with_default_gains(robot):
    h = run(robot, controller="two-mode", trials=4, duration=1.0)
    e = h.series("rms_error")
    assert np.all(np.isfinite(e))
    assert np.all(np.diff(e) < 0), e
    assert e[-1] < 0.3 * e[0], e
    assert h.to_dict()["trials"][0]["rms_learning_step"] > 0


def test_default_bandwidth_is_lowered_where_the_sampled_loop_needs_it():
    import warnings

    from replearn import ReplearnWarning

    with pytest.warns(ReplearnWarning, match="bandwidth lowered from 15 to .* on joint.s. 1, 3"):
        xarm = run("xarm7", controller="two-mode", trials=5)
    rms = xarm.series("rms_error")  # at 15 rad/s it vibrated at 1.2 rad/s RMS and saturated
    assert all(b < a for a, b in zip(rms[:-1], rms[1:], strict=True)) and rms[-1] < 0.7 * rms[0]
    assert max(xarm.series("rms_velocity_error")) < 0.1
    with warnings.catch_warnings():
        warnings.simplefilter("error", ReplearnWarning)
        run("panda", controller="two-mode", trials=1, duration=0.2)


def test_the_sampled_loop_slows_only_the_joints_of_its_fast_mode():
    """The xArm7's coaxial joints 1 and 3 make the too-fast mode; the wrist keeps 15 rad/s."""
    import warnings

    from replearn.controllers.base import Task
    from replearn.controllers.two_mode import GAIN_MARGIN, sampled_bandwidth
    from replearn.model.gains import inertia_along, sampled_loop_mode
    from replearn.runs.api import build, config_of

    b = build(config_of("xarm7", model_error=0.0))
    tr, model = b.trajectory, b.nominal
    m = inertia_along(model, tr.q)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        w = sampled_bandwidth(model, tr, m, 15.0)
    slowed = np.flatnonzero(w < 15.0)
    assert slowed.tolist() == [0, 2], w
    M = np.array([model.mass_matrix(tr.q[i]) for i in np.linspace(0, tr.steps, 50).astype(int)])
    kv = 2 * w * m
    assert sampled_loop_mode(M, GAIN_MARGIN * kv * w / 2, GAIN_MARGIN * kv, None, tr.dt)[0] < 1
    every = np.full(7, w.min())  # the former default: every joint as slow as the slowest
    assert sampled_loop_mode(M, GAIN_MARGIN * every**2 * m, GAIN_MARGIN * 2 * every * m, None,
                             tr.dt)[0] < 1  # fmt: skip
    law = b.law
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        law.reset(Task(b.reference, model, None))
    assert np.array_equal(law.joint_bandwidth, w)
    assert np.array_equal(law.lam, w / 2) and law.bandwidth_used == w.min()


@pytest.mark.slow
def test_the_rotor_allowance_learns_a_panda_whose_rotors_the_urdf_lacks():
    """Armature 0.1 kg m^2 on every joint (16 times joint 7's link inertia): gains that allow
    for a rotor (rotor=0.05) reach 10 % by trial 10; on the links' inertia only (the default,
    rotor=0) they do not."""
    fields = dict(armature=0.1, model_error=0.0, trials=10)
    rms = run("panda", **fields, gains={"rotor": 0.05}).series("rms_error")
    assert rms[9] <= 0.1 * rms[0], rms
    links = run("panda", **fields).series("rms_error")
    assert links[9] > 0.1 * links[0], links
