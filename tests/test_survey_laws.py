"""The survey laws of chapter 2 (sections 2.2-2.6) on the thesis two-link arm, the Panda and
the UR5: they learn, their convergence checks warn, bad gains are refused."""

import warnings

import numpy as np
import pytest

from replearn.controllers import Task, controller_classes
from replearn.controllers.arimoto import ArimotoD, ArimotoP, ArimotoPD
from replearn.controllers.discrete_time import DiscreteTime
from replearn.controllers.high_gain import HighGain
from replearn.controllers.newton import Newton
from replearn.controllers.sadegh import Sadegh, project
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.model.loading import load_robot
from replearn.motion.trajectory import default_motion, thesis_trajectory
from replearn.plants.rigid import RigidPlant
from replearn.runs.loop import learn
from replearn.runs.simulate import DivergenceError

CLASSES = [ArimotoD, ArimotoP, ArimotoPD, HighGain, DiscreteTime, Newton, Sadegh]
LAWS = [cls.name for cls in CLASSES]
# The ch. 8 two-link arm with its ch. 8 motion; the industrial arms with their default motion.
ROBOTS = ["two_link_ch8", "panda", "ur5"]
MODEL_ERROR = 0.2


@pytest.fixture(scope="module")
def setups():
    cache = {}

    def get(name):
        if name not in cache:
            robot = load_robot(name)
            motion = thesis_trajectory("ch8") if name == "two_link_ch8" else default_motion(robot)
            cache[name] = (robot, motion, robot.nominal(MODEL_ERROR))
        return cache[name]

    return get


def make_controller(name, **options):
    """Like the registry's, without importing the other engineers' controllers."""
    return {cls.name: cls for cls in CLASSES}[name](**options)


def rms_series(robot, law, motion, model, trials=10):
    """The RMS error per trial of the law as printed (no supervisor)."""
    history = learn(RigidPlant(robot), law, motion, model, trials=trials, supervise=False)
    return np.array(history.series("rms_error"))


def reset_with(name, setups, **options):
    """Make a law and reset it on a robot's task (where the checks run); return it."""
    robot, motion, model = setups(name)
    law = make_controller(options.pop("law"), **options)
    law.reset(Task(motion, model))
    return law


def test_every_survey_law_is_listed():
    names = controller_classes()
    for cls in CLASSES:
        assert names[cls.name] is cls
        assert "(2." in cls.summary


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("law_name", LAWS)
def test_trial_10_error_is_a_tenth_of_trial_1(law_name, robot_name, setups):
    """The issue's must-show, with every law's default gains and a 0.2 model error."""
    robot, motion, model = setups(robot_name)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ReplearnWarning)  # the defaults meet their conditions
        rms = rms_series(robot, make_controller(law_name), motion, model)
    assert np.all(np.isfinite(rms))
    assert rms[-1] <= 0.1 * rms[0], f"{law_name} on {robot_name}: {rms}"


# -- the honest failures of the laws as printed --------------------------------------------


def test_open_loop_arimoto_drifts_away_and_does_not_converge(setups):
    """(2.3) as printed (no current-trial feedback): the arm falls away from q_d in trial 1,
    far outside where the condition checked along q_d holds, and the trials do not learn."""
    robot, motion, model = setups("two_link_ch8")
    rms = rms_series(robot, make_controller("arimoto-d", feedback=False), motion, model)
    assert rms[0] > 1.0  # rad: open loop under a 20 % model error
    assert rms[-1] > 0.1 * rms[0]


def test_per_sample_newton_warns_and_diverges(setups):
    """(2.30) as printed meets (2.25) with rho = 0 but re-corrects at every sample what the
    earlier samples caused: it warns, and the error grows trial after trial."""
    robot, motion, model = setups("two_link_ch8")
    law = make_controller("newton", step="sample")
    with pytest.warns(ReplearnWarning, match="per-sample Newton"):
        try:
            rms = rms_series(robot, law, motion, model, trials=3)
        except DivergenceError:
            return
    assert law.tail.max() > 1.0
    assert rms[-1] > 10 * rms[0]


def test_newton_on_the_exact_model_converges_in_a_few_trials(setups):
    """rho = 0 of (2.30): with the true model the whole-trial Newton step removes nearly all
    the error of a PD-only first trial by trial 3, far better than the D-type (which is the
    same step without the state terms)."""
    robot, motion, _ = setups("two_link_ch8")
    exact = robot.nominal(0.0)
    newton = rms_series(robot, make_controller("newton", start="zero"), motion, exact, trials=3)
    d_type = rms_series(robot, make_controller("arimoto-d", start="zero"), motion, exact, trials=3)
    assert newton[2] < 0.01 * newton[0]
    assert newton[2] < 0.2 * d_type[2]


# -- convergence-condition checks ----------------------------------------------------------


@pytest.mark.parametrize(
    "options",
    [
        {"law": "arimoto-d", "gamma": 2.5},
        {"law": "arimoto-d", "operator": "diagonal"},  # constant diagonal: coupling of M
        {"law": "arimoto-p", "phi": 5000.0},  # dt * phi = 5
        {"law": "arimoto-pd", "gamma": 2.2},
        {"law": "discrete-time", "gamma": 2.5},
        {"law": "newton", "gain": 2.5},
        {"law": "high-gain", "alpha": 8.0},
        {"law": "sadegh", "kd": 1e4},
    ],
    ids=lambda o: "-".join(f"{k}={v}" for k, v in o.items()),
)
def test_a_gain_that_violates_the_condition_warns(options, setups):
    with pytest.warns(ReplearnWarning, match="convergence condition"):
        law = reset_with("two_link_ch8", setups, **options)
    assert law.condition >= 1.0


@pytest.mark.parametrize("law_name", LAWS)
def test_default_gains_meet_the_condition(law_name, setups):
    with warnings.catch_warnings():
        warnings.simplefilter("error", ReplearnWarning)
        law = reset_with("panda", setups, law=law_name)
    assert law.condition < 1.0


def test_arimoto_condition_is_one_minus_gamma_on_the_nominal_model(setups):
    law = reset_with("ur5", setups, law="arimoto-d", gamma=0.7)
    assert law.condition == pytest.approx(0.3, abs=1e-9)


def test_discrete_law_with_a_fixed_operator_depends_on_dt():
    """(2.25) with a fixed L: (1/2) L G phi = l dt / (2 m) passes at 1 ms and fails at 5 ms."""
    robot = load_robot("one_link_ch6")
    model = robot.nominal(MODEL_ERROR)
    m = float(np.mean([model.mass_matrix(np.array([q]))[0, 0] for q in np.linspace(0, 1, 5)]))
    l_fixed = 1000.0 * m  # (1/2) l dt / m = 0.5 at dt = 1 ms
    for dt, fails in ((1e-3, False), (5e-3, True)):
        motion = thesis_trajectory("ch6", dt=dt)
        law = make_controller("discrete-time", l=l_fixed)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            law.reset(Task(motion, model))
        warned = any(issubclass(w.category, ReplearnWarning) for w in caught)
        assert warned == fails
        assert law.condition == pytest.approx(abs(1 - 0.5 * l_fixed * dt / m), rel=0.05)


# -- bad gains -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "options",
    [
        {"law": "arimoto-d", "gamma": -1.0},
        {"law": "arimoto-d", "gamma": [1.0, 1.0, 1.0]},  # 3 values for 2 joints
        {"law": "arimoto-d", "gamma": float("nan")},
        {"law": "arimoto-p", "phi": 0.0},
        {"law": "arimoto-pd", "kp": [100.0]},
        {"law": "arimoto-d", "operator": "lower"},
        {"law": "arimoto-d", "start": "random"},
        {"law": "arimoto-d", "feedback": "maybe"},
        {"law": "discrete-time", "l": [-1.0, 1.0]},
        {"law": "discrete-time", "gamma": 0.0},
        {"law": "newton", "step": "global"},
        {"law": "newton", "gain": [1.0, -1.0]},
        {"law": "high-gain", "alpha": 0.0},
        {"law": "high-gain", "kappa": -0.1},
        {"law": "high-gain", "kv": [1.0, 2.0, 3.0]},
        {"law": "high-gain", "ka": [0.0, 1.0]},
        {"law": "sadegh", "margin": 0.0},
        {"law": "sadegh", "sigma": -1.0},
        {"law": "sadegh", "lam": [1.0, 2.0, 3.0]},
        {"law": "sadegh", "kl": [float("inf"), 1.0]},
    ],
    ids=lambda o: "-".join(f"{k}={v}" for k, v in o.items()),
)
def test_bad_gains_raise(options, setups):
    with pytest.raises(ReplearnError):
        reset_with("two_link_ch8", setups, **options)


def test_feedback_switch_reads_command_line_words(setups):
    off = reset_with("two_link_ch8", setups, law="arimoto-d", feedback="off")
    assert off.options.feedback is False
    on = reset_with("two_link_ch8", setups, law="arimoto-d", feedback=1.0)
    assert on.options.feedback is True


# -- Sadegh's projection ---------------------------------------------------------------------


def test_projection_keeps_the_band_and_jumps_back_to_the_bound():
    lower, upper, delta = np.array([0.0, 0.0, 0.0]), np.array([1.0, 1.0, 1.0]), np.full(3, 0.1)
    out = project(np.array([-0.05, -0.5, 1.5]), lower, upper, delta)
    np.testing.assert_allclose(out, [-0.05, 0.0, 1.0])


def test_sadegh_estimate_stays_within_its_bounds(setups):
    robot, motion, model = setups("two_link_ch8")
    law = make_controller("sadegh", start="zero")
    history = learn(RigidPlant(robot), law, motion, model, trials=2)
    assert history[0].record.figures["projected_samples"] > 0  # 0 lies outside the band
    assert np.all(law.w_hat >= law.lower - law.delta)
    assert np.all(law.w_hat <= law.upper + law.delta)
    # the band holds the true w_r = M q_d'' + C q_d' + g of the plant (20 % model error)
    w_true = np.array(
        [robot.inverse_dynamics(*x) for x in zip(motion.q, motion.v, motion.a, strict=True)]
    )
    assert np.all(w_true[:-1] > law.lower) and np.all(w_true[:-1] < law.upper)
