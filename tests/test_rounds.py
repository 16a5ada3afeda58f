"""``replearn learn`` round after round with the robot in the loop, supervised and not.

The robot is simulated: each round, :func:`replearn.runs.simulate.run_trial` runs the plant
with a player that knows nothing of the law but its PD and the CSV table the last round
wrote (what a robot's own controller plays); its log goes back to ``replearn learn``.
"""

import numpy as np
import pytest

import replearn
from replearn.cli import main
from replearn.controllers.base import Controller
from replearn.controllers.memory import read_memory, read_part
from replearn.runs.api import build
from replearn.runs.config import RunConfig
from replearn.runs.offline import RECORD_PREFIX, prepared_law
from replearn.runs.record import Record
from replearn.runs.simulate import TrialSettings, run_trial
from replearn.runs.supervisor import FACTOR

#: arimoto-d at gamma 3.5 (|1 - gamma| = 2.5) diverges in a few rounds of 0.5 s.
DIVERGING = dict(robot="two_link_ch4", controller="arimoto-d", gains={"gamma": 3.5}, duration=0.5)
#: pd-feedforward's defaults converge: the supervisor has nothing to do.
CONVERGING = dict(robot="two_link_ch4", controller="pd-feedforward", duration=0.5)
ROUNDS = 8


class Player(Controller):
    """A robot's own controller: the law's PD (2.16) plus a feedforward table read from CSV."""

    name = "player"

    def __init__(self, pd, table):
        self.pd, self.table = pd, table

    def command(self, i, y):
        """PD on the desired motion, the table's row i."""
        pd = self.pd
        fb = -pd.kp * (y.q - pd.q_ref[i]) - pd.kd * (y.v - pd.v_ref[i])
        return (fb if pd.feedback else 0.0 * fb), self.table[i]


def robot_rounds(folder, config, rounds, capsys, *flags):
    """Round 0, then ``rounds`` rounds of play -> log -> replearn learn; (RMS per round, lines).

    Ends early where ``replearn learn`` refuses the next table (beyond the effort limits).

    The lines are the supervisor's (``supervisor: ...``) over all rounds, as printed.
    """
    cfg = folder / "run.json"
    cfg.write_text(config.to_json())
    built = build(config)
    law, robot, reference, _ = prepared_law(config)
    law.start_trial(1)
    pd = law.table_command()  # the PD the player runs, as the law's own
    names = robot.joint_names
    head = ",".join(["t"] + [f"{p}_{n}" for p in ("q", "dq", "u") for n in names])
    first = ["--out", str(folder / "ff1.csv"), "--save-memory", str(folder / "m0.npz")]
    capsys.readouterr()
    assert main(["learn", "--config", str(cfg), *first, *flags]) == 0
    rms, said = [], []
    for k in range(1, rounds + 1):
        table = np.loadtxt(folder / f"ff{k}.csv", delimiter=",", skiprows=1)[:, 1:]
        trial = run_trial(built.plant, Player(pd, table), reference.trajectory, k,
                          TrialSettings())  # fmt: skip
        rms.append(trial.metrics()["rms_error"])
        rows = np.column_stack([trial.t, trial.q, trial.v, np.vstack([trial.u, trial.u[-1:]])])
        log = folder / f"log{k}.csv"
        np.savetxt(log, rows, delimiter=",", header=head, comments="", fmt="%.17g")
        args = ["learn", "--config", str(cfg), "--trial", str(log),
                "--memory", str(folder / f"m{k - 1}.npz"),
                "--out", str(folder / f"ff{k + 1}.csv"),
                "--save-memory", str(folder / f"m{k}.npz"), *flags]  # fmt: skip
        code = main(args)
        err = capsys.readouterr().err
        said += err.splitlines()
        if code != 0:  # a table no robot can play is refused; the robot keeps the last one
            assert code == 2 and "beyond its effort limit" in err, err
            break
    warning = "replearn: warning: "
    lines = [x[len(warning) :] for x in said if x.startswith(warning + "supervisor:")]
    return np.array(rms), lines


def _record(path):
    return Record.from_arrays(read_part(path, RECORD_PREFIX), str(path))


def test_a_diverging_law_is_supervised_round_after_round(tmp_path, capsys):
    """Unsupervised round 8 is above round 1; supervised none above 1.5 x it, the last below."""
    config = RunConfig(**DIVERGING, trials=ROUNDS)
    (tmp_path / "off").mkdir()
    (tmp_path / "on").mkdir()
    off, quiet = robot_rounds(tmp_path / "off", config, ROUNDS, capsys, "--supervise", "off")
    on, lines = robot_rounds(tmp_path / "on", config, ROUNDS, capsys)
    assert off[-1] > on[0] and off[-1] > off[0], off
    assert len(on) == ROUNDS, "supervised, no table is beyond the limits"
    assert not quiet, "--supervise off: the supervisor does not act"
    assert on.max() <= 1.5 * on[0], on
    assert on[-1] < on[0], on
    assert lines and all("\n" not in line for line in lines)
    # each line is a rise: that round's RMS error above the best before it by the margin
    record = _record(tmp_path / "on" / f"m{ROUNDS}.npz")
    assert [e.line() for e in record.events] == lines
    for event in record.events:
        k = event.trial
        assert on[k - 1] > 1.1 * on[: k - 1].min()
        # the round after a rise replays the best memory: the best round's error again
        assert on[k] == on[int(np.argmin(on[: k - 1]))]
    assert record.back_offs == len(lines)
    assert record.gain_scale == FACTOR ** len(record.factors) < 1
    assert [s.rms for s in record.seen] == list(on)
    assert record.best_trial == int(np.argmin(on)) + 1 and record.best_rms == on.min()
    # the same supervisor as a simulated run's: the same trials, up to the replay's rounding
    h = replearn.run(**DIVERGING, trials=ROUNDS, keep="all")
    sim = np.array(h.series("rms_error"))
    assert np.max(np.abs(on / sim - 1)) < 1e-9, (on, sim)
    assert len(h.annotations["supervisor"]) == len(lines)


def test_a_converging_law_is_untouched_to_the_bit(tmp_path, capsys):
    """pd-feedforward's defaults: supervised rounds are the unsupervised ones, bit for bit."""
    config = RunConfig(**CONVERGING, trials=ROUNDS)
    (tmp_path / "off").mkdir()
    (tmp_path / "on").mkdir()
    off, _ = robot_rounds(tmp_path / "off", config, ROUNDS, capsys, "--supervise", "off")
    on, lines = robot_rounds(tmp_path / "on", config, ROUNDS, capsys)
    assert not lines
    assert on.tobytes() == off.tobytes()
    assert on[-1] < on[0]
    for k in range(ROUNDS + 1):
        a, _, _ = read_memory(tmp_path / "on" / f"m{k}.npz")
        b, _, _ = read_memory(tmp_path / "off" / f"m{k}.npz")
        assert a["H"].tobytes() == b["H"].tobytes()
        assert (tmp_path / "on" / f"ff{k + 1}.csv").read_bytes() == (
            tmp_path / "off" / f"ff{k + 1}.csv"
        ).read_bytes()
    record = _record(tmp_path / "on" / f"m{ROUNDS}.npz")
    assert record.back_offs == 0 and record.learning and record.gain_scale == 1.0


def test_the_record_reads_back_as_written(tmp_path, capsys):
    config = RunConfig(**DIVERGING, trials=5)
    rms, _ = robot_rounds(tmp_path, config, 5, capsys)
    record = _record(tmp_path / "m5.npz")
    again = Record.from_arrays(record.to_arrays(), "here")
    assert again.best_memory is not None and record.best_memory is not None
    assert again.best_memory.keys() == record.best_memory.keys()
    for key, value in record.best_memory.items():
        assert again.best_memory[key].tobytes() == value.tobytes()
    assert again.seen == record.seen and again.figures == record.figures
    assert (again.back_offs, again.factors, again.learning, again.events) == (
        record.back_offs, record.factors, record.learning, record.events)  # fmt: skip
    assert (again.best_trial, again.best_rms) == (record.best_trial, record.best_rms)
    # after the rise the memory written is the best round's
    best = _record(tmp_path / "m4.npz")
    state, _, _ = read_memory(tmp_path / "m4.npz")
    assert best.events and best.events[-1].trial == 4
    assert best.best_memory is not None
    assert state["u"].tobytes() == best.best_memory["u"].tobytes()


def test_a_memory_without_a_record_starts_a_fresh_one(tmp_path, capsys):
    """replearn run's memory (no record): one line, then a record from this round on."""
    h = replearn.run(**CONVERGING, trials=1, save_memory=tmp_path / "run.npz")
    cfg = tmp_path / "run.json"
    cfg.write_text(h.config.to_json())
    names = h.true_robot.joint_names
    trial = h.trials[0]
    rows = np.column_stack([trial.t, trial.q, trial.v, np.vstack([trial.u, trial.u[-1:]])])
    head = ",".join(["t"] + [f"{p}_{n}" for p in ("q", "dq", "u") for n in names])
    np.savetxt(tmp_path / "log.csv", rows, delimiter=",", header=head, comments="", fmt="%.17g")
    assert read_part(tmp_path / "run.npz", RECORD_PREFIX) == {}
    capsys.readouterr()
    args = ["learn", "--config", str(cfg), "--trial", str(tmp_path / "log.csv"), "--memory",
            str(tmp_path / "run.npz"), "--save-memory", str(tmp_path / "m.npz")]  # fmt: skip
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "has no supervision record" in err and "starts afresh" in err
    record = _record(tmp_path / "m.npz")
    assert record.best_trial == 1 and [s.trial for s in record.seen] == [1]


def test_off_ignores_the_back_offs_and_a_changed_record_is_refused(tmp_path, capsys):
    config = RunConfig(**DIVERGING, trials=5)
    robot_rounds(tmp_path, config, 5, capsys)
    m4 = tmp_path / "m4.npz"  # after round 4 rose: the best memory at half the gain
    assert _record(m4).factors == (FACTOR,)
    cfg, log = tmp_path / "run.json", tmp_path / "log5.csv"  # played on m4's table
    base = ["learn", "--config", str(cfg), "--trial", str(log), "--memory", str(m4)]
    # off: the law at its configured gain (the next table is the raw law's update)
    assert main([*base, "--supervise", "off", "--out", str(tmp_path / "raw.csv")]) == 0
    assert main([*base, "--out", str(tmp_path / "sup.csv")]) == 0
    raw = np.loadtxt(tmp_path / "raw.csv", delimiter=",", skiprows=1)[:, 1:]
    sup = np.loadtxt(tmp_path / "sup.csv", delimiter=",", skiprows=1)[:, 1:]
    # u_{k+1} = u_k (applied) + rate x correction: the supervised change is FACTOR x the raw one
    applied = np.loadtxt(log, delimiter=",", skiprows=1)[:-1, -2:]
    change = raw - applied
    assert np.max(np.abs((sup - applied) - FACTOR * change)) < 1e-9 * np.max(np.abs(change))
    # a record that was changed: one line, nothing written
    with np.load(m4) as z:
        data = {k: z[k] for k in z.files}
    data[RECORD_PREFIX + "best"] = np.array([np.nan, 1.0])
    bad = tmp_path / "bad.npz"
    np.savez(bad, **data)
    capsys.readouterr()
    out = tmp_path / "never.csv"
    assert main(["learn", "--config", str(cfg), "--trial", str(log), "--memory", str(bad),
                 "--out", str(out)]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("replearn: error: --memory") and "supervision record" in err[-1]
    assert not out.exists()


@pytest.mark.parametrize("flag", [[], ["--supervise", "off"]])
def test_round_zero_writes_an_empty_record(tmp_path, flag):
    config = RunConfig(**CONVERGING, trials=1)
    cfg = tmp_path / "run.json"
    cfg.write_text(config.to_json())
    assert main(["learn", "--config", str(cfg), "--save-memory", str(tmp_path / "m0.npz"),
                 *flag]) == 0  # fmt: skip
    record = _record(tmp_path / "m0.npz")
    assert record.seen == () and record.events == () and record.best_trial is None
    assert record.back_offs == 0 and record.factors == () and record.learning


@pytest.mark.parametrize("fault", ["nan", "singular"])
def test_an_update_gone_wrong_goes_back_supervised_and_writes_nothing_off(
    tmp_path, capsys, monkeypatch, fault
):
    """An update that leaves NaN (or raises LinAlgError): back to the best memory, or exit 2."""
    from replearn.controllers.pd_feedforward import PDFeedforward

    config = RunConfig(**CONVERGING, trials=2)
    robot_rounds(tmp_path, config, 1, capsys)  # m0, log1, m1 (good)
    good, _, _ = read_memory(tmp_path / "m0.npz")

    def bad_learn(self, trial):
        if fault == "singular":
            raise np.linalg.LinAlgError("Singular matrix")
        self.H = self.H * np.nan

    monkeypatch.setattr(PDFeedforward, "learn", bad_learn)
    cfg, log = tmp_path / "run.json", tmp_path / "log1.csv"
    m0 = tmp_path / "m0.npz"
    base = ["learn", "--config", str(cfg), "--trial", str(log), "--memory", str(m0)]
    out, mem = tmp_path / "next.csv", tmp_path / "next.npz"
    capsys.readouterr()
    assert main([*base, "--supervise", "off", "--out", str(out), "--save-memory", str(mem)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("replearn: error: ") and not out.exists() and not mem.exists()
    assert main([*base, "--out", str(out), "--save-memory", str(mem)]) == 0
    said = [x for x in capsys.readouterr().err.splitlines() if "supervisor: trial 1" in x]
    assert len(said) == 1 and "back to trial 1's memory" in said[0], said
    back, _, _ = read_memory(mem)
    assert back["H"].tobytes() == good["H"].tobytes()
    assert _record(mem).factors == (FACTOR,)
