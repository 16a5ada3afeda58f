"""The trial loop's supervisor, and the refusal of NaN and inf in what is written for a robot."""

import json
import warnings

import numpy as np
import pytest

import replearn
from replearn import DivergenceError, ReplearnError, ReplearnWarning, TrialSettings, learn
from replearn.controllers.arimoto import ArimotoD
from replearn.controllers.memory import read_memory, save_memory, write_table
from replearn.controllers.pd_feedforward import PDFeedforward
from replearn.runs.api import build
from replearn.runs.config import RunConfig
from replearn.runs.supervisor import (
    BASE_MARGIN,
    FACTOR,
    MAX_MARGIN,
    NOISE_MARGIN,
    SCATTER_WIDTH,
    Supervisor,
)

#: D gain 3.5: |1 - gamma| = 2.5, the D-type diverges (the check says so before trial 1).
DIVERGING = dict(controller="arimoto-d", gains={"gamma": 3.5})


def _rms(history):
    return np.array(history.series("rms_error"))


def _supervised(**kw):
    """A run with the supervisor's warnings captured: (history, their lines)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        history = replearn.run("two_link_ch4", **kw)
    lines = [str(w.message) for w in caught if issubclass(w.category, ReplearnWarning)]
    return history, [line for line in lines if line.startswith("supervisor:")]


def test_diverging_gain_is_supervised():
    """arimoto-d, gamma 3.5: no trial above 1.5 x trial 1, trial 10 below trial 1."""
    history, lines = _supervised(trials=10, keep="all", **DIVERGING)
    rms = _rms(history)
    assert len(rms) == 10 and history.status == "complete"
    assert rms.max() <= 1.5 * rms[0]
    assert rms[-1] < rms[0]
    assert lines, "the supervisor said nothing"
    # one line per intervention: the trial, what rose, what was done
    assert all("\n" not in line for line in lines)
    first = lines[0]
    assert "RMS error" in first and "the best" in first
    assert f"learning gain x {FACTOR:g}" in first
    events = history.annotations["supervisor"]
    assert len(events) == len(lines)
    risen = events[0]["trial"]
    # the trial that rose is above the best by more than the base margin
    assert rms[risen - 1] > (1 + BASE_MARGIN) * rms[: risen - 1].min()
    # the next trial replays the best memory: exactly the best trial again (no noise)
    best = int(np.argmin(rms[: risen - 1]))
    assert history.trials[risen].q.tobytes() == history.trials[best].q.tobytes()
    assert json.loads(json.dumps(history.to_dict()))["annotations"]["supervisor"] == events


def test_supervise_off_diverges_as_before():
    history, lines = _supervised(trials=10, supervise=False, **DIVERGING)
    rms = _rms(history)
    assert not lines and "supervisor" not in history.annotations
    assert rms[-1] > 10 * rms[0]
    assert all(b > a for a, b in zip(rms[1:], rms[2:], strict=False))  # rises from trial 2 on
    assert history.config.supervise is False


def test_supervise_is_a_flag(capsys):
    from replearn.cli import main

    base = ["two_link_ch4", "--controller", "arimoto-d", "--gain", "gamma=3.5", "--quiet"]
    assert main([*base, "--trials", "4"]) == 0
    err = capsys.readouterr().err
    said = [line for line in err.splitlines() if "supervisor: trial" in line]
    assert said and all(line.startswith("replearn: warning: supervisor: trial") for line in said)
    assert "the run is supervised" in err  # the check's prediction says what will happen
    lines = err.splitlines()
    assert all(lines.count(line) == 1 for line in lines)  # the check's reset warns once, too
    assert main([*base, "--trials", "4", "--supervise", "off"]) == 0
    err = capsys.readouterr().err
    assert "supervisor: trial" not in err and "not supervised" in err


class NoBackOff(ArimotoD):
    """arimoto-d that cannot say how to lower its gain (the default back_off)."""

    def back_off(self, factor: float) -> bool:
        return False


@pytest.fixture(scope="module")
def built():
    return build(RunConfig(controller="arimoto-d", duration=1.0))


def test_a_law_that_cannot_back_off_stops_learning(built):
    law = NoBackOff(gamma=3.5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        history = learn(built.plant, law, built.reference, built.nominal, trials=8, keep="all")
    lines = [str(w.message) for w in caught if "supervisor:" in str(w.message)]
    assert len(lines) == 1 and "learning stops" in lines[0]
    risen = history.annotations["supervisor"][0]["trial"]
    rms = _rms(history)
    best = int(np.argmin(rms[: risen - 1]))
    # every later trial plays the best trial's memory, unchanged: the same trial exactly
    for trial in history.trials[risen:]:
        assert trial.q.tobytes() == history.trials[best].q.tobytes()


class Explodes(PDFeedforward):
    """pd-feedforward whose update after trial ``at`` makes an absurd (or NaN) table."""

    def __init__(self, at: int, value: float, **kw):
        super().__init__(**kw)
        self.at, self.value = at, value

    def learn(self, trial):
        super().learn(trial)
        if trial.index == self.at:
            self.H = self.H.copy()
            self.H[:, 0] = self.value


def test_a_divergence_stops_learning_not_the_robot(built):
    settings = TrialSettings(saturate=False)
    law = Explodes(2, 1e9)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        history = learn(built.plant, law, built.reference, built.nominal, trials=5,
                        settings=settings, keep="all")  # fmt: skip
    lines = [str(w.message) for w in caught if "supervisor:" in str(w.message)]
    assert len(lines) == 1 and "trial 3: diverged" in lines[0] and "learning stops" in lines[0]
    assert [t.index for t in history] == [1, 2, 4, 5] and history.status == "complete"
    # trials 4 and 5 play the best memory (trial 2's) without learning
    assert history.trials[2].q.tobytes() == history.trials[1].q.tobytes()
    assert history.trials[3].q.tobytes() == history.trials[1].q.tobytes()
    with pytest.raises(DivergenceError):
        learn(built.plant, Explodes(2, 1e9), built.reference, built.nominal, trials=5,
              settings=settings, supervise=False)  # fmt: skip


def test_a_non_finite_update_is_reverted(built):
    sup = Supervisor()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        history = learn(built.plant, Explodes(2, np.nan), built.reference, built.nominal,
                        trials=4, supervise=sup, keep="all")  # fmt: skip
    lines = [str(w.message) for w in caught if "supervisor:" in str(w.message)]
    assert len(lines) == 1 and "NaN or inf" in lines[0] and "'H'" in lines[0]
    assert all(np.isfinite(t.u).all() for t in history)
    assert sup.gain_scale == FACTOR
    # trial 3 played the memory of trial 2 (the best), as trial 2 did
    assert history.trials[2].q.tobytes() == history.trials[1].q.tobytes()


class Singular(PDFeedforward):
    """pd-feedforward whose update after trial ``at`` fails as a singular solve does."""

    def __init__(self, at: int, **kw):
        super().__init__(**kw)
        self.at = at

    def learn(self, trial):
        if trial.index == self.at:
            self.H = self.H + 1.0  # half-done: the failed update must leave no trace
            np.linalg.solve(np.zeros((2, 2)), np.ones(2))
        super().learn(trial)


def test_a_failed_update_stops_learning_not_the_robot(built):
    """A LinAlgError in the update (norm-optimal's Riccati solve on a hard case did this)."""
    sup = Supervisor()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        history = learn(built.plant, Singular(2), built.reference, built.nominal, trials=4,
                        supervise=sup, keep="all")  # fmt: skip
    lines = [str(w.message) for w in caught if "supervisor:" in str(w.message)]
    assert len(lines) == 1 and "its update failed (LinAlgError: Singular matrix)" in lines[0]
    assert history.status == "complete" and len(history) == 4
    assert sup.gain_scale == FACTOR
    # trial 3 played the memory of trial 2 (the best), not the half-done update
    assert history.trials[2].q.tobytes() == history.trials[1].q.tobytes()
    with pytest.raises(DivergenceError, match="update after trial 2 failed") as raised:
        learn(built.plant, Singular(2), built.reference, built.nominal, trials=4,
              supervise=False)  # fmt: skip
    assert len(raised.value.history) == 2 and raised.value.history.status == "diverged"


def test_saved_memory_is_the_best_trials_unless_the_last(tmp_path):
    """--save-memory writes the memory the best trial ran on; --save-last what follows trial K."""
    kw = dict(trials=6, supervise=False, duration=1.0, **DIVERGING)
    best_mem, best_ff = tmp_path / "best.npz", tmp_path / "best.csv"
    h = replearn.run("two_link_ch4", save_memory=best_mem, export_feedforward=best_ff, **kw)
    rms = _rms(h)
    b = int(np.argmin(rms))
    assert b < len(rms) - 1  # diverging: the best is not the last
    state, meta, _ = read_memory(best_mem)
    assert meta["trials"] == b  # it had learnt from the trials before the best
    np.testing.assert_array_equal(state["u"], h.trials[b].u_feedforward)
    table = np.loadtxt(best_ff, delimiter=",", skiprows=1)[:, 1:]
    np.testing.assert_array_equal(table, h.trials[b].u_feedforward)
    # it replays the best trial
    again = replearn.run("two_link_ch4", trials=1, memory=str(best_mem), supervise=False,
                         duration=1.0, **DIVERGING)  # fmt: skip
    assert again.trials[0].q.tobytes() == h.trials[b].q.tobytes()
    last = tmp_path / "last.npz"
    replearn.run("two_link_ch4", save_memory=last, save_last=True, **kw)
    state, meta, _ = read_memory(last)
    assert meta["trials"] == len(rms)
    assert np.max(np.abs(state["u"] - h.trials[-1].u_feedforward)) > 0


def test_memory_and_table_writers_refuse_nan_and_inf(tmp_path, built):
    law = PDFeedforward()
    learn(built.plant, law, built.reference, built.nominal, trials=1)
    law.H[3, 1] = np.inf
    with pytest.raises(ReplearnError, match="NaN or inf"):
        save_memory(tmp_path / "m.npz", law, built.true_robot, built.trajectory)
    assert not (tmp_path / "m.npz").exists()
    t = built.trajectory.t
    with pytest.raises(ReplearnError, match="NaN or inf"):
        write_table(tmp_path / "ff.csv", t, law.H, built.true_robot.joint_names)
    assert not list(tmp_path.iterdir())


# -- replearn learn with a NaN or inf in the log or the memory -------------------------------
@pytest.fixture
def offline(tmp_path):
    """A config, a first memory, a good log of trial 1 and outputs of a good round."""
    from replearn.cli import main

    h = replearn.run("two_link_ch4", controller="pd-feedforward", trials=1, duration=0.3)
    cfg = tmp_path / "run.json"
    cfg.write_text(h.config.to_json())
    m0 = tmp_path / "m0.npz"
    assert main(["learn", "--config", str(cfg), "--save-memory", str(m0)]) == 0
    names = h.true_robot.joint_names
    trial = h.trials[0]
    u = np.vstack([trial.u, np.zeros((1, len(names)))])
    rows = np.column_stack([trial.t, trial.q, trial.v, u])
    head = ",".join(["t"] + [f"{p}_{n}" for p in ("q", "dq", "u") for n in names])
    log = tmp_path / "log.csv"
    np.savetxt(log, rows, delimiter=",", header=head, comments="", fmt="%.17g")
    out, mem = tmp_path / "next.csv", tmp_path / "m1.npz"
    args = ["learn", "--config", str(cfg), "--memory", str(m0), "--trial", str(log),
            "--out", str(out), "--save-memory", str(mem)]  # fmt: skip
    assert main(args) == 0
    return {"args": args, "log": log, "m0": m0, "out": out, "mem": mem, "rows": rows,
            "head": head}  # fmt: skip


def _refused(offline, capsys, args):
    from replearn.cli import main

    before = {p: offline[p].read_bytes() for p in ("out", "mem")}
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("replearn: error: ")
    assert "NaN or" in err or "not a finite number" in err
    for p, data in before.items():
        assert offline[p].read_bytes() == data  # the last good version, untouched
    return err


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_learn_refuses_a_non_finite_log(offline, capsys, bad):
    rows = offline["rows"].copy()
    rows[17, 2] = bad
    log = offline["log"].parent / "bad.csv"
    np.savetxt(log, rows, delimiter=",", header=offline["head"], comments="", fmt="%.17g")
    args = list(offline["args"])
    args[args.index(str(offline["log"]))] = str(log)
    err = _refused(offline, capsys, args)
    assert "row 18" in err


def test_learn_resamples_a_log_off_the_grid_and_says_so(offline, capsys):
    """A time off the motion's grid: resampled onto it, one line says by how much."""
    from replearn.cli import main

    rows = offline["rows"].copy()
    rows[100, 0] += 4e-4
    log = offline["log"].parent / "jitter.csv"
    np.savetxt(log, rows, delimiter=",", header=offline["head"], comments="", fmt="%.17g")
    args = list(offline["args"])
    args[args.index(str(offline["log"]))] = str(log)
    capsys.readouterr()
    assert main(args) == 0
    said = [line for line in capsys.readouterr().err.splitlines() if "resampled" in line]
    assert len(said) == 1 and "times up to 0.0004 s off the grid" in said[0], said


@pytest.mark.parametrize("bad", [np.nan, -np.inf])
def test_learn_refuses_a_non_finite_memory(offline, capsys, bad):
    with np.load(offline["m0"]) as z:
        data = {k: z[k] for k in z.files}
    data["memory/H"] = data["memory/H"].copy()
    data["memory/H"][5, 0] = bad
    m = offline["m0"].parent / "bad.npz"
    np.savez(m, **data)
    args = list(offline["args"])
    args[args.index(str(offline["m0"]))] = str(m)
    _refused(offline, capsys, args)


# -- long runs: the default laws left running ------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("law", ["two-mode", "pd-feedforward"])
def test_left_running_no_trial_rises_far_above_the_best(law):
    """300 trials of 1 s (about 30 s each way).

    As printed (no Q-filter, which now holds these laws by itself: tests/test_all_day.py),
    the law drifts off its best; supervised, the drift is caught within twice the base
    margin, and from trial 100 on no trial is above twice the best of the run.
    """
    kw = dict(controller=law, trials=300, duration=1.0, gains={"qfilter": 0.0})
    on, _ = _supervised(**kw)
    off, _ = _supervised(supervise=False, **kw)

    def worst_rise(rms):
        return float(np.max(rms[1:] / np.minimum.accumulate(rms)[:-1]))

    rms_on, rms_off = _rms(on), _rms(off)
    assert worst_rise(rms_on) <= 1 + 2 * BASE_MARGIN
    assert rms_on[100:].max() <= 2 * rms_on.min()
    assert worst_rise(rms_off) > 2.0
    assert rms_on[-1] < rms_off[-1]


# -- the rules on made-up figures ------------------------------------------------------------
class Table(PDFeedforward):
    """pd-feedforward on the run's task, to supervise made-up trials with."""


def _fake(index, force=False):
    from types import SimpleNamespace

    ok = np.zeros((3, 2))
    return SimpleNamespace(index=index, q_measured=ok, v_measured=ok, u=ok,
                           force=ok[:, :1] if force else None)  # fmt: skip


def _watch(built, noise=False):
    law = Table()
    law.reset(replearn.controllers.base.Task(built.reference, built.nominal, built.plant.spec))
    sup = Supervisor(noise=noise)
    info = {}
    sup.start(law, 1000, info)
    return sup, info


def _figures(rms, force=None, clipped=0):
    m = {"rms_error": rms, "saturated_steps": clipped}
    if force is not None:
        m["mean_abs_force_error"] = force
    return m


def test_the_force_error_and_the_clipped_steps_rise_too(built):
    sup, info = _watch(built)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert sup.review(_fake(1, True), _figures(1e-2, force=1.0, clipped=100))
        assert sup.review(_fake(2, True), _figures(9e-3, force=1.05, clipped=100))  # within
        assert not sup.review(_fake(3, True), _figures(9e-3, force=1.2))  # force 1.2 > 1.1
        assert "force error" in info["supervisor"][-1]["what"]
        assert sup.review(_fake(4, True), _figures(9e-3, force=1.0, clipped=120))  # 120 < 120
        assert not sup.review(_fake(5, True), _figures(9e-3, force=1.0, clipped=130))
        assert "clipped" in info["supervisor"][-1]["what"]
    assert sup.gain_scale == FACTOR**2


def test_the_warning_says_a_ratio_above_the_margin(built):
    """A rise just past the margin is not printed as the margin itself (1.105, not 1.1)."""
    import re

    sup, info = _watch(built)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert sup.review(_fake(1), _figures(1e-2))
        rms = 1e-2 * (1 + BASE_MARGIN) * 1.0043  # 1.1047 x the best, beyond the floor
        assert not sup.review(_fake(2), _figures(rms))
    what = info["supervisor"][-1]["what"]
    ratio = float(re.search(r"is ([0-9.]+) x the best", what).group(1))
    assert ratio > 1 + BASE_MARGIN, what
    assert abs(ratio - rms / 1e-2) < 1e-3


def test_noise_and_scatter_widen_the_margin(built):
    quiet, _ = _watch(built)
    noisy, _ = _watch(built, noise=True)
    assert quiet.margin() == BASE_MARGIN
    assert noisy.margin() == NOISE_MARGIN
    # a smooth fall is no scatter: the margin stays the base one
    for k in range(1, 31):
        quiet.review(_fake(k), _figures(1e-2 * 0.8**k))
    assert quiet.margin() == BASE_MARGIN and not quiet.events
    # 10 % scatter around a level: the margin is about SCATTER_WIDTH x 10 %, nothing acts
    rng = np.random.default_rng(0)
    for k, e in enumerate(1e-3 * (1 + 0.1 * rng.standard_normal(100)), 1):
        noisy.review(_fake(k), _figures(float(e)))
    assert 0.6 * SCATTER_WIDTH * 0.1 < noisy.margin() <= MAX_MARGIN
    assert not noisy.events


def test_an_adapter_keeps_the_inner_laws_memory_and_its_own(panda):
    from replearn.controllers.adapters import adapt
    from replearn.controllers.base import Task
    from replearn.scenarios import make_setup

    setup = make_setup(panda, wall="x>0.7", force=10.0, duration=0.3)
    law = adapt(PDFeedforward(), setup.plant)
    law.reset(Task(setup.reference, panda.nominal(0.2), setup.plant.spec))
    state = law.memory_state()
    assert set(state) == {"inner/H", "memory_force"}
    law.inner.H = law.inner.H + 1.0
    law.memory_force = law.memory_force + 2.0
    law.load_memory(state)
    np.testing.assert_array_equal(law.inner.H, state["inner/H"])
    np.testing.assert_array_equal(law.memory_force, state["memory_force"])
    assert law.back_off(0.5) and law.inner.beta == 0.45 and law.force_rate == 0.5


@pytest.mark.slow  # three 2 s Panda trials
def test_norm_optimal_refuses_a_step_its_unstable_model_predicts():
    """Every realistic difference at once with delays of 2 samples each way: the model
    norm-optimal fits to trial 1 (armature and friction, 0.94 % residual) is unstable along
    the trial, its step predicting an RMS error that is not finite. Refused before it is
    played, and made again at once on the fit without joint friction (one line says so): no
    supervisor line, trial 2 below trial 1, no step clipped. (Before that fallback trial 2
    replayed trial 1's memory; docs/readings.md, "norm-optimal at the default model error".)
    """
    fields = dict(
        remove_tool="panda_hand", perturb=0.3, joint_friction="panda", armature=0.05,
        measure_delay=2, command_delay=2,
    )  # fmt: skip
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        history = replearn.run("panda", controller="norm-optimal", trials=3, model_error=0,
                               **fields)  # fmt: skip
    said = [str(w.message) for w in caught]
    again = [m for m in said if "made again on the model fitted without joint friction" in m]
    assert len(again) == 1 and "step after trial 1 predicts an RMS error of nan" in again[0], said
    assert not [m for m in said if "supervisor:" in m], said
    rms = _rms(history)
    assert rms[1] < 0.8 * rms[0] and rms[2] < rms[1], rms
    assert history.series("saturated_steps")[1] == 0
