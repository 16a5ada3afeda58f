"""Defaults that hold over long runs: the Q-filter on where a law's update amplifies.

The fast tests check the defaults themselves (no trials); the slow one runs 300 trials and
checks that no trial after the 50th climbs back to more than twice the best before it
(docs/readings.md, "All day: defaults that hold").
"""

import numpy as np
import pytest

from replearn import load_robot, run
from replearn.cases.base import as_printed
from replearn.cli import main
from replearn.controllers import make_controller
from replearn.controllers.base import Task
from replearn.controllers.qfilter import default_cutoff
from replearn.controllers.registry import controller_class
from replearn.motion.trajectory import default_motion

#: the laws whose update amplifies some frequency: the Q-filter is on by default.
FILTERED = ("two-mode", "pd-feedforward", "sadegh", "discrete-time", "arimoto-p")
#: the laws that hold without it: off by default (on with --noise).
UNFILTERED = ("arimoto-d", "arimoto-pd", "newton")


@pytest.fixture(scope="module")
def task():
    robot = load_robot("two_link_ch4")
    return Task(default_motion(robot, duration=1.0), robot.nominal(0.2))


@pytest.mark.parametrize("law", FILTERED)
def test_the_q_filter_is_on_by_default_at_the_loops_cutoff(task, law):
    assert controller_class(law).Options().qfilter is None  # auto
    c = make_controller(law)
    c.reset(task)
    assert c.qfilter is not None
    bandwidth = getattr(c, "bandwidth_used", None) or c.options.bandwidth
    assert c.qfilter.cutoff == pytest.approx(default_cutoff(task.dt, bandwidth))
    assert c.qfilter.dt == task.dt


@pytest.mark.parametrize("law", UNFILTERED)
def test_the_laws_that_hold_keep_it_off(task, law):
    assert controller_class(law).Options().qfilter == 0.0
    c = make_controller(law)
    c.reset(task)
    assert c.qfilter is None


@pytest.mark.parametrize("law", FILTERED + UNFILTERED)
def test_as_printed_switches_off_only_what_differs(task, law):
    """The cases' options give the law as printed: no Q-filter, no forgetting."""
    printed = as_printed(law)
    assert set(printed) <= {"qfilter", "forgetting"}
    assert ("qfilter" in printed) == (law in FILTERED)
    c = make_controller(law, **printed)
    c.reset(task)
    assert c.qfilter is None and not c.options.forgetting
    assert as_printed(law, {"qfilter": 5.0})["qfilter"] == 5.0  # the case's own wins


@pytest.mark.parametrize("law", FILTERED)
def test_controllers_shows_the_new_default(capsys, law):
    assert main(["controllers", law]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if "qfilter" in line)
    assert "auto: 10 bandwidth / 2 pi" in row and "default 0 " not in row


def test_q_filter_zero_is_the_update_as_printed(task):
    """With qfilter=0 the two-mode memory is S_hat_{k-1} - K_L r_k exactly (4.27)."""
    robot = load_robot("two_link_ch4")
    tr = task.trajectory
    h = run(robot, controller="two-mode", trials=2, duration=1.0, gains={"qfilter": 0})
    printed = h[0].record.S_hat
    h2 = run(robot, controller="two-mode", trials=2, duration=1.0)
    filtered = h2[0].record.S_hat
    # Trial 1 is the same (the filter acts between trials); its stored S_hat_1 too.
    assert np.allclose(printed, filtered)
    assert h[0].metrics()["rms_error"] == pytest.approx(h2[0].metrics()["rms_error"])
    assert h[1].metrics()["rms_error"] != h2[1].metrics()["rms_error"]
    assert printed.shape == (tr.steps, 2)


def climb(rms: np.ndarray, after: int = 50) -> float:
    """max over trials k > ``after`` of RMS_k / min(RMS_1..RMS_{k-1}): how far it climbs back."""
    best_before = np.minimum.accumulate(rms)[:-1]
    return float(np.max(rms[after:] / best_before[after - 1 :]))


def test_climb_is_the_error_against_the_best_before_it():
    falling = np.geomspace(1.0, 1e-3, 100)
    assert climb(falling) == pytest.approx(falling[1] / falling[0])  # below 1: still falling
    rising = np.concatenate([falling[:60], falling[59] * np.geomspace(1, 8, 40)])
    assert climb(rising) == pytest.approx(8.0)


@pytest.mark.slow
def test_three_hundred_trials_hold():
    """300 trials of 1 s on two_link_ch4, the defaults of two-mode and pd-feedforward.

    After trial 50 no trial's RMS error or RMS velocity error exceeds 2x the best of the
    trials before it, and the last trial is within 2x of the run's best; two-mode as
    printed (no Q-filter) climbs back past that (docs/readings.md, "All day: defaults that
    hold"). The run's best is not yet reached by trial 50: both laws still converge slowly
    there (two-mode's trial 51 is ~3x its best of 300, pd-feedforward's ~5x).
    """
    for law in ("two-mode", "pd-feedforward"):
        h = run("two_link_ch4", controller=law, trials=300, duration=1.0)
        e = np.array(h.series("rms_error"))
        v = np.array(h.series("rms_velocity_error"))
        assert climb(e) <= 2.0 and climb(v) <= 2.0, (law, climb(e), climb(v))
        assert e[-1] <= 2.0 * np.min(e) and v[-1] <= 2.0 * np.min(v), law
    gains = as_printed("two-mode")
    printed = run("two_link_ch4", controller="two-mode", trials=300, duration=1.0, gains=gains,
                  supervise=False)  # the law as printed, unsupervised  # fmt: skip
    assert climb(np.array(printed.series("rms_error"))) > 2.0
