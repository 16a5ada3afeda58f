"""The convergence check: fast against exact, verdicts against runs, the CLI, auto gains."""

import numpy as np
import pytest

from replearn import load_robot
from replearn.cli import main
from replearn.controllers import make_controller
from replearn.motion.trajectory import default_motion
from replearn.plants import RigidPlant
from replearn.runs.check import check
from replearn.runs.loop import learn


@pytest.fixture(scope="module")
def two_link():
    robot = load_robot("two_link_ch4")
    return RigidPlant(robot), default_motion(robot, duration=1.0), robot.nominal(0.2)


@pytest.mark.parametrize(
    "law, gains",
    [("pd-feedforward", {"qfilter": 0}), ("arimoto-pd", {}), ("arimoto-d", {"gamma": 2.5})],
)
def test_fast_and_exact_agree(two_link, law, gains):
    """The frozen-time norm is between 2 % below and 10 % above the lifted one.

    Above: the frozen-time H-infinity norm is the infinite-horizon map's, which a finite
    (1 s) lifted map approaches from below, taken at the worst of 5 postures; the lifted
    power iteration is itself a lower bound. Below by 2 % at most: 5 postures and 160
    frequencies may miss the worst point by that much. The radius from the diagonal blocks
    at 41 samples is within 1e-3 of the one at every sample (the blocks vary smoothly).
    Without a Q-filter (pd-feedforward's default one makes the fast radius a frozen-time
    estimate).
    """
    plant, tr, model = two_link
    fast = check(plant, make_controller(law, **gains), tr, model)
    exact = check(plant, make_controller(law, **gains), tr, model, exact=True)
    assert fast.verdict == exact.verdict
    assert 0.98 * exact.norm <= fast.norm <= 1.10 * exact.norm
    assert fast.radius == pytest.approx(exact.radius, rel=1e-3, abs=1e-6)


def test_model_ilc_fast_is_monotone_like_exact(two_link):
    """Norm-optimal: T = H^-1 S is self-adjoint with eigenvalues in (0, 1]; the exact power
    iteration (a lower bound) and the fast figure are both at most 1."""
    plant, tr, model = two_link
    fast = check(plant, make_controller("norm-optimal"), tr, model)
    exact = check(plant, make_controller("norm-optimal"), tr, model, exact=True)
    assert fast.verdict == exact.verdict == "converges monotonically"
    assert exact.norm <= fast.norm + 1e-9


def test_diverging_gain_is_said_and_the_run_grows(two_link):
    """Gamma = 3.5: rho = 2.5 (the diagonal blocks, i.e. (2.3)'s own condition); the run
    falls for a trial, then grows ~1.7x per trial (0.020 rad at trial 2, 0.87 at 10)."""
    plant, tr, model = two_link
    result = check(plant, make_controller("arimoto-d", gamma=3.5), tr, model)
    assert result.verdict == "diverges" and result.radius > 2
    with pytest.warns(Warning):
        law = make_controller("arimoto-d", gamma=3.5)
        history = learn(plant, law, tr, model, trials=10, supervise=False)  # as printed
    rms = [m["rms_error"] for m in history.metrics()]
    assert rms[-1] > 10 * min(rms)


def test_cli_check_prints_a_line_per_figure(capsys):
    code = main(["check", "two_link_ch4", "--controller", "arimoto-pd", "--duration", "1"])
    out = capsys.readouterr().out.splitlines()
    assert code == 0
    assert out[0].startswith("per-trial contraction")
    assert out[1].startswith("spectral radius")
    assert out[2] == "verdict: converges monotonically"
    assert main(["check", "two_link_ch4", "--controller", "no-such-law"]) == 2
    assert (
        main(["check", "two_link_ch4", "--controller", "pd-feedforward", "--gain", "beta=7"]) == 2
    )
    assert main(["check", "two_link_ch4", "--controller", "neural", "--duration", "1"]) == 0
    assert "not checkable" in capsys.readouterr().out


def test_cli_check_says_which_differences_it_leaves_out(capsys):
    """A delay can make a law diverge that the check calls convergent: the check says so."""
    base = ["check", "two_link_ch4", "--controller", "arimoto-pd", "--duration", "0.3",
            "--band", "1:1"]  # fmt: skip
    assert main(base) == 0
    assert "not in this prediction" not in capsys.readouterr().out
    assert main([*base, "--measure-delay", "20", "--perturb", "0.3"]) == 0
    last = capsys.readouterr().out.splitlines()[-1]
    assert last.startswith("not in this prediction: --perturb 0.3, --measure-delay 20 ")


@pytest.mark.parametrize("name", ["two_link_ch4", "panda"])
def test_beta_auto_keeps_its_margin(name):
    """Beta=auto: the largest beta with the margin; on these arms no beta is monotone in
    the kp metric (a diagonal PD on a coupled inertia, gravity stiffness of the order of
    kp: ||I - beta F|| > 1 at a few Hz), so it is the largest whose worst frequency grows
    by at most 10 % per trial, and a warning says so."""
    robot = load_robot(name)
    tr = default_motion(robot, duration=1.0)
    law = make_controller("pd-feedforward", beta="auto")
    with pytest.warns(Warning, match="monotonically"):
        result = check(RigidPlant(robot), law, tr, robot.nominal(0.2))
    assert 0 < law.beta < 2
    assert result.norm <= 1.1 + 1e-6


def test_qfilter_option_of_every_feedforward_law(two_link):
    plant, tr, model = two_link
    for law in ("pd-feedforward", "arimoto-pd", "discrete-time", "newton", "two-mode"):
        c = make_controller(law, qfilter="auto", forgetting=0.01)
        history = learn(plant, c, tr, model, trials=2)
        assert np.isfinite(history.metrics()[-1]["rms_error"])
        assert c.qfilter is not None


@pytest.mark.parametrize("qfilter", [0.0, None])
def test_two_mode_learning_map_predicts_the_next_change(two_link, qfilter):
    """Two-mode is checkable: its map T, applied to one trial's change of S_hat, gives the
    next trial's change, measured on the robot itself (no model error: the trial model is
    the plant's, linearised along q_d; what is left is the linearisation's rest)."""
    from replearn.core.task import Task
    from replearn.runs.history import Keep

    plant, tr, _ = two_link
    robot = plant.robot
    law = make_controller("two-mode", qfilter=qfilter)
    history = learn(plant, law, tr, robot, trials=4, keep=Keep.ALL, supervise=False)
    ff = [trial.u_feedforward for trial in history]  # S_hat_{k-1}, as trial k applied it
    first, second = ff[2] - ff[1], ff[3] - ff[2]
    T, Tt = make_controller("two-mode", qfilter=qfilter).learning_map(Task(tr, robot))
    miss = np.linalg.norm(T(first) - second) / np.linalg.norm(second)
    print(f"qfilter={qfilter}: ||T dS_2 - dS_3|| / ||dS_3|| = {miss:.3e}")
    assert miss < 0.02
    # the adjoint is the adjoint: <T x, y> = <x, T^T y>
    y = np.random.default_rng(0).standard_normal(first.shape)
    assert np.vdot(T(first), y) == pytest.approx(np.vdot(first, Tt(y)), rel=1e-9)
