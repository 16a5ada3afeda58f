"""A History: every trial's figures, the time series of the first, best and last trials."""

from __future__ import annotations

import json

import numpy as np
import pytest

import replearn
from replearn.core.trial import Trial, TrialSummary
from replearn.errors import ReplearnError
from replearn.motion.trajectory import Trajectory
from replearn.runs.history import History, Keep, Resolved, RunStatus

STEPS = 20


def _trial(index: int, offset: float) -> Trial:
    """A trial of one joint whose position error is ``offset`` at every sample."""
    t = np.linspace(0.0, 0.02, STEPS + 1)
    zeros = np.zeros((STEPS + 1, 1))
    desired = Trajectory(t, zeros, zeros, zeros, name="still")
    q = np.full((STEPS + 1, 1), offset)
    u = np.ones((STEPS, 1))
    return Trial(index, desired, q, zeros.copy(), q.copy(), zeros.copy(), u, u, 0 * u)


def _history(keep: Keep) -> History:
    resolved = Resolved("arm", 1, "law", "rigid", "still", 1e-3, 0.02)
    return History(resolved, keep=keep)


# RMS errors per trial: a new best at trial 3 (trial 2 goes), the best of all trial 5.
OFFSETS = [3.0, 1.0, 0.9, 5.0, 0.5, 4.0, 0.7]


def test_first_best_last_keeps_three_trials_and_every_trial_s_figures():
    history = _history(Keep.FIRST_BEST_LAST)
    for k, offset in enumerate(OFFSETS, 1):
        history.add(_trial(k, offset))
        rms = [abs(o) for o in OFFSETS[:k]]
        best = 1 + int(np.argmin(rms))
        assert len(history.trials) <= 3
        assert history.kept == tuple(sorted({1, best, k}))
        assert len(history) == len(history.summaries) == k
    assert history.series("rms_error") == pytest.approx(OFFSETS)
    assert [s.trial for s in history.summaries] == list(range(1, len(OFFSETS) + 1))
    assert history[0].index == 1 and history[-1].index == len(OFFSETS) and history[4].index == 5
    assert [t.index for t in history] == [1, 5, 7]
    with pytest.raises(ReplearnError, match="keep='all'"):
        history[1]
    with pytest.raises(IndexError):
        history[len(OFFSETS)]


def test_keep_all_keeps_every_trial_with_the_same_figures():
    every, few = _history(Keep.ALL), _history(Keep.FIRST_BEST_LAST)
    for k, offset in enumerate(OFFSETS, 1):
        every.add(_trial(k, offset))
        few.add(_trial(k, offset))
    assert every.kept == tuple(range(1, len(OFFSETS) + 1))
    assert every.to_dict() == few.to_dict()
    assert [every[k].index for k in range(len(OFFSETS))] == list(every.kept)


def test_a_run_keeps_first_best_last_by_default_and_all_on_request():
    kw = dict(controller="pd-feedforward", trials=5, duration=0.2)
    few = replearn.run("two_link_ch4", **kw)
    every = replearn.run("two_link_ch4", keep="all", **kw)
    assert len(few) == len(every) == 5 and len(every.trials) == 5 and len(few.trials) <= 3
    rms = every.series("rms_error")
    assert few.kept == tuple(sorted({1, 1 + int(np.argmin(rms)), 5}))
    assert few.series("rms_error") == rms  # the same figures for every trial
    for trial in few:
        np.testing.assert_array_equal(trial.q, every[trial.index - 1].q)


def test_the_json_is_config_resolved_status_and_trials():
    history = replearn.run("two_link_ch4", trials=2, duration=0.2, stop_rms=1.0)
    data = json.loads(json.dumps(history.to_dict()))
    assert list(data) == ["config", "resolved", "status", "trials"]
    assert data["status"] == {"state": "stopped", "reason": "RMS error below stop_rms"}
    assert history.status is RunStatus.STOPPED and len(history) == 1
    assert data["resolved"]["robot"] == "two_link_ch4" and data["resolved"]["dof"] == 2
    assert data["resolved"]["duration"] == 0.2 and data["config"]["duration"] == 0.2
    again = History.from_dict(data)
    assert again.status is RunStatus.STOPPED and again.reason == history.reason
    assert again.resolved == history.resolved and again.config == history.config
    assert [s.to_dict() for s in again.summaries] == data["trials"]


def test_a_summary_reads_back_its_json_entry():
    trial = _trial(1, 0.25)
    trial.record.figures["rms_learning_step"] = 0.5
    trial.figures["payload_change_kg"] = 0.1
    summary = trial.summary()
    entry = summary.to_dict()
    assert entry["rms_learning_step"] == 0.5 and entry["payload_change_kg"] == 0.1
    assert "rms_feedback" not in entry and "mean_abs_force_error" not in entry
    back = TrialSummary.from_dict(entry)
    assert back.to_dict() == entry and back.rms_error == pytest.approx(0.25)
    assert trial.metrics() == summary.metrics() == {k: entry[k] for k in summary.metrics()}


def test_keep_is_a_flag_with_its_help_and_a_checked_word(tmp_path, capsys):
    from replearn.cli import main
    from replearn.cli.parser import build_parser

    help_text = build_parser()._subparsers._group_actions[0].choices["run"].format_help()
    assert "--keep KEEP" in help_text and "first-best-last" in help_text
    out = tmp_path / "all.json"
    argv = ["run", "--trials", "3", "--duration", "0.2", "--quiet", "--json", str(out)]
    assert main([*argv, "--keep", "all"]) == 0
    assert json.loads(out.read_text())["config"]["keep"] == "all"
    capsys.readouterr()
    assert main([*argv, "--keep", "some"]) == 2
    err = capsys.readouterr().err
    assert "keep" in err and "first-best-last" in err and err.count("\n") == 1
