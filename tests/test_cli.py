"""The command line (`replearn run`, `robots`, `controllers`) and replearn.run from Python."""

import argparse
import dataclasses
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import replearn
import replearn.runs.api
from replearn import History
from replearn.cli import build_parser, main
from replearn.controllers import controller_classes
from replearn.model.loading import ARMS, shipped_robots

TRIAL_KEYS = {
    "trial",
    "max_abs_error",
    "rms_error",
    "rms_velocity_error",
    "abs_sum_error",
    "feedback_share",
}
#: a quick run: the ch. 8 arm, 3 half-second trials.
QUICK = ["two_link_ch8", "--trials", "3", "--duration", "0.5", "--quiet"]


def table_rows(text):
    """The rows of the per-trial table in ``replearn run``'s output, as lists of cells."""
    lines = text.splitlines()
    head = next(i for i, line in enumerate(lines) if line.split()[:2] == ["trial", "max|e|"])
    rows = []
    for line in lines[head + 1 :]:
        if not line.split() or not line.split()[0].isdigit():
            break  # the lines below the table: what fb share is, what was learnt and saved
        rows.append(line.split())
    return rows


# -- replearn run ------------------------------------------------------------------------------


def test_run_without_arguments_runs_the_builtin_default(capsys):
    assert main([]) == 0
    out, err = capsys.readouterr()
    expected = replearn.runs.api.run()  # what the default is, from Python
    assert expected.robot in shipped_robots(), "the default is a thesis arm"
    assert len(expected) == 10
    assert expected.controller == replearn.runs.api.DEFAULT_CONTROLLER
    assert expected.table() in out
    rows = table_rows(out)
    assert [int(r[0]) for r in rows] == list(range(1, 11))
    assert "trial 10/10" in err, "a progress bar over the trials on stderr"
    # A learning controller: the error falls.
    assert float(rows[-1][2]) < 0.2 * float(rows[0][2])


def test_run_json_writes_the_issue_json(tmp_path, capsys):
    path = tmp_path / "out.json"
    assert main(["run", *QUICK, "--json", str(path)]) == 0
    out, _ = capsys.readouterr()
    d = json.loads(path.read_text())
    assert list(d) == ["config", "resolved", "status", "trials"]
    r = d["resolved"]
    assert (r["robot"], r["dof"], r["controller"]) == (
        "two_link_ch8",
        2,
        replearn.runs.api.DEFAULT_CONTROLLER,
    )
    assert r["dt"] == pytest.approx(1e-3) and r["duration"] == pytest.approx(0.5)
    assert d["status"] == {"state": "complete", "reason": None}
    assert [t["trial"] for t in d["trials"]] == [1, 2, 3]
    for entry, row in zip(d["trials"], table_rows(out), strict=True):
        assert TRIAL_KEYS <= set(entry)
        assert float(row[2]) == pytest.approx(entry["rms_error"], rel=1e-3)


def test_cli_options_reach_replearn_run(tmp_path, capsys):
    """The command line and replearn.run with the same options give the same JSON."""
    path = tmp_path / "out.json"
    argv = [
        *["run", *QUICK, "--controller", "pd", "--gain", "kp=400,200", "--noise"],
        *["--seed", "4", "--model-error", "0.1", "--integrator", "euler", "--payload", "0.3"],
        *["--initial-error", "0.01", "--no-saturation", "--json", str(path)],
    ]
    assert main(argv) == 0
    capsys.readouterr()
    history = replearn.runs.api.run(
        "two_link_ch8",
        controller="pd",
        gains={"kp": [400.0, 200.0]},
        trials=3,
        duration=0.5,
        noise=True,
        seed=4,
        model_error=0.1,
        integrator="euler",
        payload=0.3,
        initial_error=0.01,
        saturate=False,
    )
    assert isinstance(history, History)
    assert json.loads(path.read_text()) == json.loads(json.dumps(history.to_dict()))


def test_robot_without_the_run_word(capsys):
    assert main(["two_link_ch10", "--trials", "1", "--duration", "0.2", "--quiet"]) == 0
    out, _ = capsys.readouterr()
    lines = out.splitlines()
    assert lines[0].startswith("check: two-mode is marginal")  # the check, before trial 1
    assert lines[1].startswith("two_link_ch10") and len(table_rows(out)) == 1


def test_same_seed_same_json_twice(tmp_path, capsys):
    """Must show: the same seed gives identical JSON twice (the default run, noise on)."""
    paths = [tmp_path / f"{k}.json" for k in range(3)]
    for path, seed in zip(paths, ["3", "3", "4"], strict=True):
        argv = ["run", "--noise", "--payload-variation", "0.1", "--seed", seed, "--quiet"]
        assert main([*argv, "--json", str(path)]) == 0
    capsys.readouterr()
    first, again, other = (p.read_text() for p in paths)
    assert first == again
    assert first != other
    assert len(json.loads(first)["trials"]) == 10


# -- listings ---------------------------------------------------------------------------------


#: a run with its progress bar (QUICK without --quiet).
SHOWN = ["two_link_ch8", "--trials", "3", "--duration", "0.5"]


def test_the_progress_bar_is_tqdms_on_stderr_and_quiet_turns_it_off(capsys):
    assert main(["run", *SHOWN]) == 0
    out, err = capsys.readouterr()
    assert "trial 3/3" in err and "100%" in err, "tqdm's bar over the trials"
    last = replearn.runs.api.run("two_link_ch8", trials=3, duration=0.5).series("rms_error")[-1]
    assert f"RMS e {last:.3e}" in err, "the last trial's RMS error beside it"
    assert err.endswith("\n") and "trial 3/3" not in out, "the bar ends its line, on stderr"
    assert "\r" not in err and err.count("trial 3/3") == 1, "not a terminal: one line, not redrawn"
    assert len(table_rows(out)) == 3
    assert main(["run", *SHOWN, "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_an_interrupt_under_the_bar_keeps_the_table_and_says_so(capsys, monkeypatch):
    from replearn.cli.progress import ProgressBar
    from replearn.errors import ReplearnWarning

    shown = ProgressBar.__call__

    def then_interrupt(self, k, n, metrics):
        shown(self, k, n, metrics)
        if k == 2:
            import warnings

            warnings.warn("said while the bar is drawn", ReplearnWarning, stacklevel=1)
            raise KeyboardInterrupt

    monkeypatch.setattr(ProgressBar, "__call__", then_interrupt)
    assert main(["run", *SHOWN]) == 130
    out, err = capsys.readouterr()
    assert len(table_rows(out)) == 2, "the finished trials' table"
    assert "trial 2/3" in err
    assert "replearn: warning: said while the bar is drawn" in err.splitlines()
    assert err.endswith("\nreplearn: interrupted; 2 finished trial(s) kept.\n"), err


def test_an_interrupted_run_still_saves_the_best_memory(tmp_path, capsys, monkeypatch):
    """Ctrl-C on a run left going: --save-memory and --export-feedforward are written, with
    the best finished trial's memory (also under --save-last: the cut trial may be half-learnt)."""
    from replearn.cli.progress import ProgressBar

    shown = ProgressBar.__call__

    def then_interrupt(self, k, n, metrics):
        shown(self, k, n, metrics)
        if k == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(ProgressBar, "__call__", then_interrupt)
    mem, ff, out = tmp_path / "m.npz", tmp_path / "ff.csv", tmp_path / "run.json"
    argv = ["run", *SHOWN, "--save-memory", str(mem), "--export-feedforward", str(ff),
            "--json", str(out), "--save-last"]  # fmt: skip
    assert main(argv) == 130
    err = capsys.readouterr().err
    rms = [t["rms_error"] for t in json.loads(out.read_text())["trials"]]
    said = re.search(r"ff.csv: the memory trial (\d+) ran on \(the best\)\.\n$", err)
    assert said and mem.is_file() and ff.is_file(), err
    k = int(said.group(1))  # the best the supervisor had reviewed when Ctrl-C came
    assert rms[k - 1] <= min(rms[:k])
    again = replearn.runs.api.run("two_link_ch8", trials=1, duration=0.5, memory=str(mem))
    assert again.series("rms_error")[0] == rms[k - 1]  # that trial, replayed


def test_a_run_stopped_by_stop_rms_says_so(capsys):
    argv = ["run", "two_link_ch8", "--trials", "20", "--duration", "0.3", "--stop-rms", "1"]
    assert main([*argv, "--quiet"]) == 0
    last = capsys.readouterr().out.splitlines()[-1]
    assert "; stopped after trial 1 of 20: its RMS e is below --stop-rms 1; saved:" in last


def test_reproduce_draws_a_bar_per_run(capsys):
    assert main(["reproduce", "ch2", "--trials", "2"]) == 0
    err = capsys.readouterr().err
    assert "ch2, run 1" in err and "ch2, run 2" in err and "trial 2/2" in err


def test_robots_lists_what_can_be_loaded(capsys):
    assert main(["robots"]) == 0
    out, _ = capsys.readouterr()
    names = {line.split()[0] for line in out.splitlines() if line.startswith("  ")}
    assert set(shipped_robots()) <= names
    assert set(ARMS) <= names
    assert {"two_link_ch4", "panda", "ur5"} <= names


def test_controllers_lists_name_then_summary(capsys):
    assert main(["controllers"]) == 0
    out, _ = capsys.readouterr()
    classes = controller_classes()
    lines = out.splitlines()
    assert len(lines) == len(classes)
    listed = {}
    for line in lines:
        name, summary = line.split(None, 1)
        listed[name] = summary.strip()
    assert listed == {name: cls.summary for name, cls in classes.items()}
    assert {"pd", "pd-feedforward", "computed-torque"} <= set(listed)
    assert all(listed.values()), "every controller says what it is"


# -- bad input ----------------------------------------------------------------------------------

MISSING_LINK = """<robot name="broken"><link name="base"/>
<joint name="j1" type="revolute"><parent link="base"/><child link="nowhere"/>
<axis xyz="0 0 1"/><limit effort="1" velocity="1" lower="-1" upper="1"/></joint></robot>"""

BAD_INPUT = {
    "missing URDF": (["run", "{tmp}/no_such_robot.urdf"], "no such file"),
    "URDF not XML": (["run", "{tmp}/garbage.urdf"], "XML"),
    "URDF missing link": (["run", "{tmp}/broken.urdf"], "nowhere"),
    "unknown robot": (["run", "not_a_robot_name"], "unknown robot"),
    "unknown controller": (["run", "--controller", "no-such-law"], "unknown controller"),
    "dt zero": (["run", "--dt", "0"], "dt"),
    "dt negative": (["run", "--dt", "-0.001"], "dt"),
    "gain length": (["run", "two_link_ch4", "--gain", "kp=1,2,3"], "kp"),
    "unknown gain": (["run", "--gain", "nonsense=1"], "nonsense"),
    "no trials": (["run", "--trials", "0"], "trials"),
    "infinite duration": (["run", "--duration", "inf"], "duration"),
    "unknown trajectory": (["run", "--trajectory", "ch99"], "ch99"),
    "trajectory too small": (["run", "panda", "--trajectory", "ch4"], "moves 2 joints"),
    "model error": (["run", "--model-error", "1.5"], "model_error"),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUT))
def test_bad_input_is_one_line_on_stderr_and_exit_2(case, tmp_path, capsys):
    (tmp_path / "garbage.urdf").write_text("this is not xml")
    (tmp_path / "broken.urdf").write_text(MISSING_LINK)
    argv, fragment = BAD_INPUT[case]
    argv = [a.format(tmp=tmp_path) for a in argv]
    assert main([*argv, "--quiet"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("replearn: error: ")
    assert fragment in lines[0]


# -- the console script, out of process ----------------------------------------------------------


def console_script():
    found = shutil.which("replearn", path=str(Path(sys.executable).parent)) or shutil.which(
        "replearn"
    )
    if found is None:
        pytest.skip("the replearn console script is not installed")
    return found


def test_console_script_runs_and_writes_json(tmp_path):
    path = tmp_path / "run.json"
    done = subprocess.run(
        [console_script(), "run", *QUICK, "--json", str(path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert [int(r[0]) for r in table_rows(done.stdout)] == [1, 2, 3]
    assert len(json.loads(path.read_text())["trials"]) == 3


def test_console_script_bad_input_exit_2():
    done = subprocess.run(
        [console_script(), "run", "--controller", "no-such-law"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert done.stderr.count("\n") == 1 and done.stderr.startswith("replearn: error: ")


# -- replearn.run from Python ----------------------------------------------------------------------

#: CLI option dest -> RunConfig field, where the names differ.
RENAMED = {"gain": "gains"}
#: CLI options about where the run comes from or what to do with its result.
NOT_IN_CONFIG = {
    "config",
    "quiet",
    "json",
    "plot",
    "html",
    "view",
    "save_memory",
    "export_feedforward",
    "save_last",
}
#: the plant's flags, which make RunConfig.plant.
PLANT_FLAGS = {"flexible", "constraint", "wall", "force"}


def test_every_run_config_field_is_a_flag_and_every_flag_a_field():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    cli = {a.dest for a in sub.choices["run"]._actions if a.dest != "help"} - NOT_IN_CONFIG
    fields = {f.name for f in dataclasses.fields(replearn.RunConfig)} - {"plant"}
    assert {RENAMED.get(d, d) for d in cli} == fields | PLANT_FLAGS


def test_run_returns_a_history():
    history = replearn.runs.api.run("two_link_ch4", trials=2, duration=0.3, controller="pd")
    assert isinstance(history, History)
    assert (history.robot, history.controller, len(history)) == ("two_link_ch4", "pd", 2)
    assert [t["trial"] for t in history.to_dict()["trials"]] == [1, 2]


def test_run_is_replearn_run():
    assert replearn.run is replearn.runs.api.run
