"""What a run writes and says: its files while it runs (kill -9), refusals, the header."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from replearn.cli import main
from replearn.controllers.memory import read_memory
from replearn.fileio import read_csv
from replearn.runs.outputs import Every

RUN = ["run", "two_link_ch4", "--controller", "pd-feedforward", "--duration", "0.2"]


def test_every_waits_its_seconds_and_ten_times_a_slow_write(monkeypatch):
    now = [100.0]
    monkeypatch.setattr(time, "monotonic", lambda: now[0])
    every = Every(2.0)
    assert every.ready()  # the first write at once
    every.done(started=100.0)
    now[0] = 101.9
    assert not every.ready()
    now[0] = 102.0
    assert every.ready()
    every.done(started=101.5)  # a write of 0.5 s: the next one 5 s later
    now[0] = 106.9
    assert not every.ready()
    now[0] = 107.0
    assert every.ready()


def _json_writes(tmp_path, monkeypatch, trials: int) -> int:
    """How many times ``replearn run --json`` writes its file over ``trials`` fast trials."""
    import replearn.cli.run as cli_run

    writes = []
    real = cli_run.write_atomically

    def counting(path, data):
        writes.append(len(data))
        real(path, data)

    monkeypatch.setattr(cli_run, "write_atomically", counting)
    out = tmp_path / "r.json"
    argv = [*RUN, "--duration", "0.05", "--trials", str(trials), "--json", str(out), "--quiet"]
    assert main(argv) == 0
    assert len(json.loads(out.read_text())["trials"]) == trials  # the final file, whole
    return len(writes)


def test_the_json_is_not_written_after_every_trial(tmp_path, monkeypatch, capsys):
    started = time.monotonic()
    writes = _json_writes(tmp_path, monkeypatch, 40)
    seconds = time.monotonic() - started
    # once at the first trial, once per 2 s of wall time, once at the end (not 40 times)
    assert writes <= 2 + seconds / 2.0 + 1
    assert writes < 40


def _kill_when_written(tmp_path) -> tuple[str, ...]:
    """Start a long run, SIGKILL it once its memory has been written twice; the outputs' paths."""
    mem, ff, js = tmp_path / "m.npz", tmp_path / "ff.csv", tmp_path / "r.json"
    argv = [sys.executable, "-m", "replearn.cli", *RUN, "--trials", "100000", "--quiet"]
    argv += ["--save-memory", str(mem), "--export-feedforward", str(ff), "--json", str(js)]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline, seen = time.monotonic() + 120, set()
        while time.monotonic() < deadline and len(seen) < 2 and proc.poll() is None:
            if mem.exists():
                seen.add(mem.stat().st_mtime_ns)
            time.sleep(0.02)
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        if proc.stderr:
            proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    return str(mem), str(ff), str(js)


@pytest.mark.slow
def test_a_run_killed_9_leaves_the_best_trials_memory_and_feedforward(tmp_path):
    mem, ff, js = _kill_when_written(tmp_path)
    state, meta, _ = read_memory(mem)  # a whole file that loads
    best = meta["trials"] + 1  # the trial that ran on it
    assert best >= 2
    data = json.loads(open(js).read())  # the JSON: a valid file of the trials so far
    assert len(data["trials"]) >= 1
    # The same run stopped after that trial writes at its end the memory that trial ran on
    # (it was the best of the trials up to the write, so the best of the first `best`).
    ref_mem, ref_ff = tmp_path / "ref.npz", tmp_path / "ref.csv"
    argv = [*RUN, "--trials", str(best), "--quiet", "--save-memory", str(ref_mem)]
    assert main([*argv, "--export-feedforward", str(ref_ff)]) == 0
    ref_state, ref_meta, _ = read_memory(ref_mem)
    assert ref_meta["trials"] == meta["trials"]
    assert sorted(state) == sorted(ref_state)
    for name in state:
        np.testing.assert_array_equal(state[name], ref_state[name])
    head, rows, _ = read_csv(ff, "--export-feedforward")
    ref_head, ref_rows, _ = read_csv(ref_ff, "--export-feedforward")
    assert head == ref_head
    np.testing.assert_array_equal(rows, ref_rows)
    # and the killed run's memory runs again
    assert main([*RUN, "--trials", "1", "--quiet", "--memory", mem]) == 0


def test_a_feedforward_beyond_the_effort_limits_is_refused_and_the_file_kept(tmp_path, capsys):
    ff = tmp_path / "dv.csv"
    law = ["run", "two_link_ch4", "--controller", "arimoto-d", "--gain", "gamma=3.5"]
    law += ["--supervise", "off", "--duration", "0.5", "--quiet"]
    assert main([*law, "--trials", "30", "--save-last", "--export-feedforward", str(ff)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"replearn: error: --export-feedforward {ff}: joint joint")
    assert "beyond its effort limit 500 N m" in err and "drop --save-last" in err
    value = float(err.split(" asks ")[1].split()[0])
    assert abs(value) > 500
    # what is on disk is the best trial's table, written while the run ran: playable
    _, rows, _ = read_csv(ff, "--export-feedforward")
    assert np.abs(rows[:, 1:]).max() <= 500
    kept = int(err.split("keep trial ")[1].split("'")[0])
    ref = tmp_path / "ref.csv"
    assert main([*law, "--trials", str(kept), "--export-feedforward", str(ref)]) == 0
    np.testing.assert_array_equal(rows, read_csv(ref, "--export-feedforward")[1])


def test_learn_refuses_a_feedforward_beyond_the_effort_limits(tmp_path):
    from replearn.core.task import Task
    from replearn.errors import ReplearnError
    from replearn.runs.api import build, config_of
    from replearn.runs.offline import write_next

    config = config_of("two_link_ch4", controller="pd-feedforward", duration=0.2)
    built = build(config)
    law = built.law
    law.reset(Task(built.told, built.nominal, built.plant.spec))
    limit = built.true_robot.limits.effort
    law.load_memory({k: np.asarray(v) + 2 * limit.max() for k, v in law.memory_state().items()})
    out, save = tmp_path / "next.csv", tmp_path / "next.npz"
    out.write_text("t,joint1,joint2\n0,1,2\n")  # the last good version
    with pytest.raises(ReplearnError, match=r"--out .*next.csv: joint joint\d at t = "):
        write_next(law, built.true_robot, built.told, config, 1, str(out), str(save))
    assert out.read_text() == "t,joint1,joint2\n0,1,2\n" and not save.exists()


# -- the header says every difference of the true robot ----------------------------------------
#: each difference (a RunConfig field), a value off its default, and what its clause says.
DIFFERENCES = [
    ("remove_tool", "panda_hand", "without panda_hand"),
    ("perturb", 0.3, "perturbed 0.3 (seed 0)"),
    ("tool", "0.5:c=0,0,0.1", "a tool of 0.5 kg (c=0,0,0.1)"),
    ("armature", 0.1, "armature 0.1 kg m^2"),
    ("joint_friction", "coulomb:fc=1", "joint friction coulomb:fc=1"),
    ("payload", 1.5, "a payload of 1.5 kg"),
    ("payload_variation", 0.1, "+-10%"),
    ("friction", True, "the URDF's joint damping and friction"),
    ("measure_delay", 2, "sensors read 2 samples late"),
    ("command_delay", 1, "commands 1 sample late"),
    ("encoder_resolution", 0.001, "encoders of 0.001 rad"),
    ("known_delay", 1, "told its readings are 1 sample late"),
]


def test_every_difference_of_the_true_robot_has_its_clause():
    from replearn.cli.run import _UNSEEN
    from replearn.runs.config import RunConfig
    from replearn.runs.realistic import differences

    assert differences(RunConfig()) == ()
    for name, value, said in DIFFERENCES:
        clauses = differences(RunConfig().with_changes(**{name: value}))
        assert len(clauses) == 1 and said in clauses[0], (name, clauses)
    # every difference the check leaves out is one the header says
    assert set(_UNSEEN) <= {name for name, _, _ in DIFFERENCES}
    both = differences(RunConfig().with_changes(perturb=0.3, measure_delay=2))
    assert len(both) == 2


def test_the_header_and_the_json_say_the_differences(tmp_path, capsys):
    out = tmp_path / "r.json"
    argv = [*RUN, "--trials", "1", "--quiet", "--perturb", "0.3", "--measure-delay", "2"]
    assert main([*argv, "--known-delay", "2", "--json", str(out)]) == 0
    header = capsys.readouterr().out.splitlines()[1]
    resolved = json.loads(out.read_text())["resolved"]
    assert resolved["robot"] == "two_link_ch4"  # the URDF's name; how it differs, beside it
    assert resolved["differences"] == [
        "bodies perturbed 0.3 (seed 0)",
        "sensors read 2 samples late",
        "the law told its readings are 2 samples late (--known-delay)",
    ]
    assert header.startswith("two_link_ch4 (2 dof)")
    assert f"; true robot and loop: {', '.join(resolved['differences'])}" in header


# -- replearn check writes nothing, and says so ------------------------------------------------
def test_check_refuses_the_output_flags_by_name(tmp_path, capsys):
    from replearn.cli.parser import OUTPUT_FLAGS

    base = ["check", "two_link_ch4", "--controller", "arimoto-pd", "--duration", "0.2"]
    for flag, takes_value in OUTPUT_FLAGS.items():
        target = tmp_path / f"x{flag.replace('-', '_')}.png"
        code = main([*base, flag, *([str(target)] if takes_value else [])])
        err = capsys.readouterr().err.strip()
        assert code == 2 and len(err.splitlines()) == 1, (flag, err)
        assert err.startswith(f"replearn: error: replearn check writes no files: drop {flag} ")
        assert not target.exists()
    assert main([*base, "--quiet"]) == 0  # taken, does nothing
    assert not _offered(["check", "--help"], capsys) & set(OUTPUT_FLAGS)
    assert _offered(["run", "--help"], capsys) >= set(OUTPUT_FLAGS)


def _offered(argv: list[str], capsys) -> set[str]:
    """The flags a --help lists (at the start of its lines)."""
    assert main(argv) == 0
    return set(re.findall(r"^\s+(--[a-z-]+)", capsys.readouterr().out, re.M))


# -- --model with --model-error ----------------------------------------------------------------
def test_a_model_error_with_a_model_of_its_own_is_refused(capsys):
    import replearn
    from replearn.errors import ReplearnError

    argv = ["run", "two_link_ch8", "--model", "two_link_ch8_nominal", "--trials", "1"]
    assert main([*argv, "--model-error", "0.2", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "replearn: error: model_error (--model-error) 0.2 is not used with model (--model) "
        "two_link_ch8_nominal: the controller's model is that robot as its URDF gives it; "
        "drop one of them."
    )
    with pytest.raises(ReplearnError, match="is not used with model"):
        replearn.run("two_link_ch8", model="two_link_ch8_nominal", model_error=0.1, trials=1)
    # the model alone, and a config that has one (its model_error kept as written), run
    from replearn.runs.api import config_of
    from replearn.runs.config import RunConfig

    config = config_of("two_link_ch8", model="two_link_ch8_nominal", trials=1)
    assert config.model == "two_link_ch8_nominal"
    assert RunConfig.from_dict(config.to_dict()).model == config.model


def test_a_write_that_fails_while_the_run_runs_does_not_stop_it(tmp_path, monkeypatch):
    import replearn
    import replearn.runs.best_files as best_files

    calls = []
    real = best_files.feedforward_table

    def first_fails(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("a law's table that fails to compute")
        return real(*args, **kwargs)

    monkeypatch.setattr(best_files, "feedforward_table", first_fails)
    ff, mem = tmp_path / "ff.csv", tmp_path / "m.npz"
    history = replearn.run("two_link_ch4", controller="pd-feedforward", trials=3, duration=0.1,
                           export_feedforward=ff, save_memory=mem)  # fmt: skip
    assert len(history) == 3 and len(calls) >= 2  # trial 1's write failed, the last one ran
    assert read_memory(mem)[1]["trials"] == history.memory_for - 1 and ff.exists()


def test_a_diverged_run_keeps_the_best_trials_memory_and_says_so(tmp_path, capsys):
    mem = tmp_path / "m.npz"
    argv = ["run", "two_link_ch4", "--controller", "arimoto-d", "--gain", "gamma=20"]
    argv += ["--supervise", "off", "--no-saturation", "--trials", "30", "--duration", "0.5"]
    assert main([*argv, "--quiet", "--save-memory", str(mem)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert " diverged at t = " in err
    best = int(err.split("the memory trial ")[1].split()[0])
    assert err.endswith(f"{mem}: the memory trial {best} ran on (the best).")
    assert read_memory(mem)[1]["trials"] == best - 1


@pytest.mark.parametrize("law", ["two-mode", "norm-optimal"])
def test_memory_and_feedforward_of_a_law_over_flexible_joints(tmp_path, capsys, law):
    """The adapter's inner law keeps the memory; the table is read with the motors' state.

    Both were refused or crashed: --save-memory said two-mode 'keeps no memory' (the flexible
    adapter names none of its own), --export-feedforward of norm-optimal raised a ValueError
    (its loop reads the motors, which the table's measurements lacked).
    """
    mem, ff = tmp_path / "m.npz", tmp_path / "ff.csv"
    argv = ["run", "two_link_ch4", "--flexible", "3000,0.05", "--controller", law,
            "--trials", "2", "--duration", "0.3", "--quiet"]  # fmt: skip
    assert main([*argv, "--save-memory", str(mem), "--export-feedforward", str(ff)]) == 0
    capsys.readouterr()
    table = np.loadtxt(ff, delimiter=",", skiprows=1)
    assert table.shape == (300, 3) and np.all(np.isfinite(table)) and np.abs(table[:, 1:]).max() > 0
    state, _, _ = read_memory(mem)
    assert state and all(np.all(np.isfinite(v)) for v in state.values())
    assert main([*argv, "--memory", str(mem)]) == 0
