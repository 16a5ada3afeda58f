"""The learning loop: trials, early stop, payload changes, the History and its JSON."""

import json

import numpy as np
import pytest

from replearn import History, MeasurementNoise, ReplearnError, TrialSettings, learn, load_robot
from replearn.controllers.pd import PD
from replearn.controllers.pd_feedforward import PDFeedforward
from replearn.motion.trajectory import default_motion, thesis_trajectory
from replearn.plants.flexible import FlexiblePlant
from replearn.plants.rigid import RigidPlant
from replearn.runs.history import RunStatus

JSON_KEYS = {"config", "resolved", "status", "trials"}
RESOLVED_KEYS = {"robot", "dof", "controller", "dt", "duration", "trajectory", "model"}
TRIAL_KEYS = {
    "trial",
    "max_abs_error",
    "rms_error",
    "rms_velocity_error",
    "abs_sum_error",
    "feedback_share",
}


@pytest.fixture(scope="module")
def arm():
    return load_robot("two_link_ch4")


@pytest.fixture(scope="module")
def traj():
    return thesis_trajectory("ch4", duration=1.0)


class Spy(PDFeedforward):
    """pd-feedforward that logs the loop's calls."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.calls = []

    def reset(self, task):
        self.calls.append(("reset", None))
        super().reset(task)

    def start_trial(self, index):
        self.calls.append(("start", index))

    def learn(self, trial):
        self.calls.append(("learn", trial.index))
        super().learn(trial)


class SpyPlant(RigidPlant):
    """A rigid plant that remembers every robot it was rebuilt around."""

    def __init__(self, robot, log):
        super().__init__(robot)
        self.log = log

    def with_robot(self, robot):
        self.log.append(robot)
        return SpyPlant(robot, self.log)


def run(arm, traj, **kw):
    """learn() on the arm; every trial's time series kept (tests/test_history.py: the default)."""
    kw.setdefault("trials", 3)
    kw.setdefault("keep", "all")
    return learn(
        RigidPlant(arm), kw.pop("law", None) or PDFeedforward(), traj, arm.nominal(0.2), **kw
    )


# -- the loop ---------------------------------------------------------------------------------


def test_runs_n_trials_and_learns_between_them(arm, traj):
    law = Spy()
    history = run(arm, traj, trials=4, law=law)
    assert isinstance(history, History)
    assert len(history) == 4 and [t.index for t in history] == [1, 2, 3, 4]
    assert law.calls == [
        ("reset", None),
        ("start", 1),
        ("learn", 1),
        ("start", 2),
        ("learn", 2),
        ("start", 3),
        ("learn", 3),
        ("start", 4),
    ]


def test_the_controller_keeps_what_it_needs_of_the_last_trial(arm, traj):
    history = run(arm, traj, trials=3, law=PDFeedforward(beta=0.7, qfilter=0))
    first, second, third = history.trials
    np.testing.assert_array_equal(first.u_feedforward, 0.0)
    # (2.20) as printed (qfilter=0): H_2 = H_1 + beta T_1 and H_3 = H_2 + beta T_2, T the
    # applied feedback.
    np.testing.assert_allclose(second.u_feedforward, 0.7 * first.u_feedback, rtol=1e-12)
    np.testing.assert_allclose(
        third.u_feedforward, 0.7 * (first.u_feedback + second.u_feedback), rtol=1e-12
    )
    assert history.series("rms_error")[2] < history.series("rms_error")[0]


def test_a_reset_controller_can_be_reused(arm, traj):
    law = PDFeedforward()
    a = run(arm, traj, trials=2, law=law)
    b = run(arm, traj, trials=2, law=law)
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())


def test_stops_once_the_error_is_below_stop_rms(arm, traj):
    full = run(arm, traj, trials=6)
    rms = full.series("rms_error")
    assert all(b < a for a, b in zip(rms[:-1], rms[1:], strict=True)), rms
    stop = float(np.sqrt(rms[2] * rms[3]))  # between trials 3 and 4
    law = Spy()
    short = run(arm, traj, trials=6, stop_rms=stop, law=law)
    assert len(short) == 4
    assert short.series("rms_error") == rms[:4]
    assert short.series("rms_error")[-1] < stop <= min(short.series("rms_error")[:-1])
    # Nothing is learned after the last trial run.
    assert [c for c in law.calls if c[0] == "learn"] == [("learn", 1), ("learn", 2), ("learn", 3)]


def test_stop_rms_not_reached_runs_every_trial(arm, traj):
    assert len(run(arm, traj, trials=3, stop_rms=1e-12)) == 3


def test_bad_loop_input(arm, traj):
    with pytest.raises(ReplearnError, match="trials must be >= 1"):
        run(arm, traj, trials=0)
    with pytest.raises(ReplearnError, match="payload_variation"):
        run(arm, traj, payload_variation=1.0)
    with pytest.raises(ReplearnError, match="moves 2 joints"):
        panda = load_robot("panda")
        learn(RigidPlant(panda), PD(), traj, panda)

    # A rigid law on flexible joints runs inside the motor loop adapter
    # (replearn.controllers.adapters); a law made for flexible joints is refused on a rigid
    # arm, with the law's reason.
    flexible = learn(FlexiblePlant(arm, 1e3, 0.1), PD(), traj, arm, trials=1)
    assert flexible.status is RunStatus.COMPLETE and flexible.reason is None
    from replearn.controllers import make_controller

    with pytest.raises(ReplearnError, match="does not run on a rigid plant: it commands"):
        learn(RigidPlant(arm), make_controller("flexible-singular"), traj, arm)


# -- payload variation -----------------------------------------------------------------------


def test_payload_variation_changes_the_true_plant_from_trial_two(arm, traj):
    log = []
    variation = 0.3
    history = learn(
        SpyPlant(arm, log), PDFeedforward(), traj, arm.nominal(0.2), trials=4, seed=3,
        payload_variation=variation,
    )  # fmt: skip
    entries = history.to_dict()["trials"]
    changes = [e["payload_change_kg"] for e in entries]
    assert changes[0] == 0.0
    last_body = arm.model.frames[arm.ee_frame_id].parentJoint
    base_mass = arm.model.inertias[last_body].mass
    assert all(0 < abs(c) <= variation * base_mass for c in changes[1:]), changes
    assert len(set(changes[1:])) == 3, "a new draw every trial"
    # The plant of trial k carries the recorded change (trial 1 ran on the robot itself).
    assert len(log) == 3
    for robot, change in zip(log, changes[1:], strict=True):
        assert robot.model.inertias[last_body].mass == pytest.approx(base_mass + change)
    assert history.trials[0].figures["payload_change_kg"] == 0.0


def test_payload_variation_leaves_trial_one_alone(arm, traj):
    plain = run(arm, traj, trials=2, seed=3)
    varied = run(arm, traj, trials=2, seed=3, payload_variation=0.3)
    for key in ("q", "v", "u", "u_feedback", "u_feedforward"):
        np.testing.assert_array_equal(getattr(plain[0], key), getattr(varied[0], key))
    assert not np.array_equal(plain[1].q, varied[1].q), "trial 2 ran on another plant"
    assert "payload_change_kg" not in plain.to_dict()["trials"][0]


# -- the History and its JSON -------------------------------------------------------------------


def independent_figures(trial):
    e = trial.q - trial.desired.q
    ev = trial.v - trial.desired.v
    fb, ff = np.abs(trial.u_feedback).sum(), np.abs(trial.u_feedforward).sum()
    return {
        "trial": trial.index,
        "max_abs_error": np.abs(e).max(),
        "rms_error": np.sqrt((e**2).sum() / e.size),
        "rms_velocity_error": np.sqrt((ev**2).sum() / ev.size),
        "abs_sum_error": np.abs(e).sum(),
        "feedback_share": fb / (fb + ff),
    }


def test_history_json_has_the_issue_keys_and_the_figures_of_the_arrays(arm, traj):
    history = run(arm, traj, trials=3, settings=TrialSettings(noise=MeasurementNoise()))
    d = json.loads(json.dumps(history.to_dict()))  # JSON-able as it is
    assert set(d) == JSON_KEYS and d["config"] is None  # learn() from Python: no RunConfig
    r = d["resolved"]
    assert RESOLVED_KEYS <= set(r)
    assert (r["robot"], r["dof"], r["controller"]) == ("two_link_ch4", 2, "pd-feedforward")
    assert r["dt"] == pytest.approx(1e-3) and r["duration"] == pytest.approx(1.0)
    assert r["model"] == arm.nominal(0.2).name and r["trajectory"] == traj.name
    assert d["status"] == {"state": "complete", "reason": None}
    assert len(d["trials"]) == 3
    for entry, trial in zip(d["trials"], history.trials, strict=True):
        assert TRIAL_KEYS <= set(entry)
        expected = independent_figures(trial)
        assert entry["trial"] == expected.pop("trial")
        for key, value in expected.items():
            assert entry[key] == pytest.approx(value, rel=1e-12), key
    assert d["trials"][0]["feedback_share"] == 1.0  # trial 1: no feedforward yet
    assert d["trials"][2]["feedback_share"] < d["trials"][1]["feedback_share"] < 1.0


def test_history_keeps_every_time_series(arm, traj):
    history = run(arm, traj, trials=2)
    n, N = arm.dof, traj.steps
    for trial in history:
        for key in ("q", "v", "q_measured", "v_measured"):
            assert getattr(trial, key).shape == (N + 1, n)
        for key in ("u", "u_feedback", "u_feedforward"):
            assert getattr(trial, key).shape == (N, n)
        np.testing.assert_allclose(trial.u, trial.u_feedback + trial.u_feedforward)
    assert history.series("rms_error") == [m["rms_error"] for m in history.metrics()]


def test_history_table_has_a_row_per_trial(arm, traj):
    history = run(arm, traj, trials=3)
    lines = history.table().splitlines()
    head = ["trial", "max|e|", "rad", "RMS", "e", "rad", "RMS", "e'", "rad/s", "fb", "share"]
    assert lines[0].split() == head
    assert len(lines) == 4
    for line, m in zip(lines[1:], history.metrics(), strict=True):
        cells = line.split()
        assert int(cells[0]) == m["trial"]
        assert float(cells[2]) == pytest.approx(m["rms_error"], rel=1e-3)
        assert float(cells[4]) == pytest.approx(m["feedback_share"], abs=1e-3)


def noisy_varied(arm, seed):
    traj = default_motion(arm, duration=0.5)
    settings = TrialSettings(noise=MeasurementNoise())
    history = run(arm, traj, trials=3, seed=seed, settings=settings, payload_variation=0.1)
    return json.dumps(history.to_dict())


def test_same_seed_same_json_other_seed_other_json(arm):
    first = noisy_varied(arm, seed=5)
    assert noisy_varied(arm, seed=5) == first
    assert noisy_varied(arm, seed=6) != first
