"""Nothing lost, nothing silently wrong: bad input, interrupts and outputs of ``replearn run``."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import replearn
from replearn.cli import main
from replearn.controllers import Controller, registry
from replearn.controllers.pd import PDOptions
from replearn.errors import ReplearnError

QUICK = ["--trials", "2", "--duration", "0.3", "--quiet"]


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("replearn: error: "), err
    return err[0]


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["reproduce", "ch4", "--trials", "0"], "--trials"),
        (["run", "--controller", ""], "--controller is empty"),
        (["run", ""], "robot is empty"),
        (["run", "--stop-rms", "nan"], "stop_rms must be finite"),
        (["run", "--stop-rms", "-1"], "stop_rms must be > 0"),
        (["run", "--flexible", ""], "--flexible needs a value"),
        (["run", "--gain", "kp="], "needs a value"),
        (["run", "--gain", "kp=abc"], "option kp takes numbers"),
        (["run", "--gain", "bandwidth=fast"], "option bandwidth takes a number"),
        (["run", "--gain", "bandwidth=1,2"], "one number, not a list"),
        (["run", "--seed=-1"], "seed must be >= 0"),
        (["run", "--dt", "1e-9"], "above the cap"),
        (["run", "--dt", "1e-7", "--duration", "1"], "above the cap"),
        (["run", "--trials", "many"], "trials"),
        (["run", "--bogus"], "unrecognized arguments: --bogus"),
        (["run", "--plot", "out.pdf"], "PNG or SVG"),
    ],
)
def test_bad_input_is_one_line_and_exit_2_before_any_trial(argv, said, capsys):
    started = time.perf_counter()
    assert main(argv) == 2
    assert said in one_line_error(capsys)
    assert time.perf_counter() - started < 5  # refused up front, not after a run


def test_the_sample_cap_can_be_lifted():
    config = replearn.RunConfig(dt=1e-5, duration=3.0, max_samples=400_000)
    assert config.max_samples == 400_000
    with pytest.raises(ReplearnError, match="--max-samples"):
        replearn.RunConfig(dt=1e-5, duration=3.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"trials": "3"},
        {"trials": 2.5},
        {"dt": "0.001"},
        {"duration": "1"},
        {"model_error": "0.2"},
        {"noise": 0.5},
        {"controller": None},
        {"gains": [1, 2]},
        {"stop_rms": float("nan")},
    ],
)
def test_python_arguments_are_checked_up_front(kwargs):
    with pytest.raises(ReplearnError) as info:
        replearn.run("two_link_ch4", **kwargs)
    assert "\n" not in str(info.value)


def test_output_paths_are_checked_and_their_folders_made_before_the_first_trial(tmp_path, capsys):
    deep = tmp_path / "a" / "b" / "out.json"
    assert main(["run", *QUICK, "--json", str(deep), "--plot", str(tmp_path / "c" / "f.png")]) == 0
    assert json.loads(deep.read_text())["status"]["state"] == "complete"
    assert (tmp_path / "c" / "f.png").stat().st_size > 0
    capsys.readouterr()
    assert main(["run", *QUICK, "--json", str(tmp_path)]) == 2
    assert "is a folder" in one_line_error(capsys)
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as a user who can write anywhere")
        assert main(["run", *QUICK, "--json", str(locked / "x.json")]) == 2
        assert "not writable" in one_line_error(capsys)
    finally:
        locked.chmod(0o700)


def test_saturation_is_said_in_one_line_and_in_the_table(capsys):
    assert main(["run", "--gain", "kp=1e9", *QUICK]) == 0
    out, err = capsys.readouterr()
    (head,) = [line for line in out.splitlines() if line.startswith("trial ")]
    assert "clipped" in head
    warning = [line for line in err.splitlines() if line.startswith("replearn: warning:")]
    assert len(warning) == 1 and "effort limits" in warning[0]


def test_auto_locked_joints_are_named_in_the_header(capsys):
    assert main(["run", "panda", *QUICK]) == 0
    header = capsys.readouterr().out.splitlines()[1]  # after the check's line
    assert "locked automatically: panda_finger_joint1, panda_finger_joint2" in header
    assert "--keep-gripper" in header


class _Explodes(Controller):
    """PD whose command becomes NaN in trial 3 (a divergence, on purpose)."""

    name = "explodes-in-trial-3"
    summary = "test law"
    Options = PDOptions

    def start_trial(self, index):
        self.index = index

    def command(self, i, y):
        tr = self.task.trajectory
        u = -400.0 * (y.q - tr.q[i]) - 40.0 * (y.v - tr.v[i])
        return (u * np.nan if self.index == 3 and i > 10 else u), np.zeros_like(u)


def test_a_divergence_keeps_the_finished_trials(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(registry, "_REGISTERED", {})
    registry.register(_Explodes)
    out = tmp_path / "run.json"
    argv = ["run", "--controller", _Explodes.name, "--trials", "5", "--duration", "0.3"]
    assert main([*argv, "--quiet", "--json", str(out)]) == 2
    stdout, err = capsys.readouterr()
    data = json.loads(out.read_text())
    assert len(data["trials"]) == 2 and data["status"]["state"] == "diverged"
    assert data["status"]["reason"].startswith("trial 3 diverged at t = ")
    # the check, the header, the table's head, two trials, what fb share is
    assert len(stdout.splitlines()) == 1 + 1 + 1 + 2 + 1
    assert err.strip().splitlines()[-1].startswith("replearn: error: ")


def _run_until(tmp_path, sig: int) -> tuple[subprocess.CompletedProcess, dict]:
    out = tmp_path / "run.json"
    # --json is written after the first trial, then every 2 s: the run outlasts the second
    argv = [sys.executable, "-m", "replearn.cli", "run", "--trials", "100000", "--duration", "0.5"]
    proc = subprocess.Popen(
        [*argv, "--quiet", "--json", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if out.exists() and len(json.loads(out.read_text())["trials"]) >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr), json.loads(
        out.read_text()
    )


@pytest.mark.parametrize(
    ("sig", "code", "word"),
    [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")],
)
def test_an_interrupt_ends_with_the_table_the_file_and_one_line(tmp_path, sig, code, word):
    done, data = _run_until(tmp_path, sig)
    assert done.returncode == code
    assert "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith(f"replearn: {word}")
    rows = [line for line in done.stdout.splitlines() if line[:5].strip().isdigit()]
    assert len(rows) == len(data["trials"]) >= 2
    assert data["status"] == {"state": "interrupted", "reason": None}
    assert data["config"]["trials"] == 100000


def test_a_closed_pipe_ends_quietly(tmp_path):
    script = f"{sys.executable} -m replearn.cli run --trials 3 --duration 0.3 --quiet | head -1"
    done = subprocess.run(script, shell=True, capture_output=True, text=True, timeout=120)
    assert done.stdout.count("\n") == 1
    assert "Traceback" not in done.stderr and "BrokenPipe" not in done.stderr
