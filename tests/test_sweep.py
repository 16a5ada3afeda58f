"""`replearn sweep`: specs expanded into RunConfigs, runs on a real Dask cluster, a kill-safe
Parquet folder that a second start finishes, error rows, the figure."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("dask.distributed")
pq = pytest.importorskip("pyarrow.parquet")

import replearn  # noqa: E402
from replearn.cli import main  # noqa: E402
from replearn.errors import ReplearnError  # noqa: E402
from replearn.runs.config import RunConfig  # noqa: E402
from replearn.sweep import load_spec, open_sweep, run_key, run_one, run_sweep  # noqa: E402
from replearn.sweep.spec import apply  # noqa: E402
from replearn.sweep.store import SweepStore  # noqa: E402

REPO = Path(__file__).resolve().parents[1]

#: 12 short runs: beta x model error x seed, with noise (so the seed matters).
SPEC_12 = """
[base]
robot = "two_link_ch4"
controller = "pd-feedforward"
trials = 3
duration = 0.3
noise = true

[grid]
gains.beta = [0.2, 0.5, 1.0]
model_error = [0.0, 0.2]
seed = [0, 1]
"""

#: 24 runs at dt 0.1 ms (about 0.15 s each): long enough to be killed halfway.
#: 24 runs of about a third of a second each (compiled trials), one task each (batch = 1, so
#: every run is a part file of its own and the kill comes between them).
SPEC_KILL = """
[base]
robot = "two_link_ch4"
controller = "pd-feedforward"
trials = 2
duration = 3.0
dt = 1e-4

[grid]
gains.beta = [0.2, 0.4, 0.6, 0.8, 1.0, 1.2]
model_error = [0.0, 0.1, 0.2, 0.3]

[sweep]
batch = 1
"""


def write(tmp_path, text, name="spec.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def cluster():
    """A real LocalCluster: 2 worker processes, one thread each."""
    from dask.distributed import Client, LocalCluster

    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as c:
        with Client(c) as client:
            yield c, client


def rows(table):
    return table.sort_by("run").to_pylist()


# -- spec: expansion, keys, refusals (no cluster) ----------------------------------------------
def test_grid_is_the_cartesian_product_in_order_with_stable_keys():
    spec = load_spec(
        {
            "base": {"controller": "pd-feedforward", "trials": 2},
            "grid": {"robot": ["two_link_ch4", "two_link_ch8"], "gains": {"beta": [0.2, 0.5]}},
        }
    )
    runs = spec.runs()
    assert [(r.config.robot, r.config.gains["beta"]) for r in runs] == [
        ("two_link_ch4", 0.2),
        ("two_link_ch4", 0.5),
        ("two_link_ch8", 0.2),
        ("two_link_ch8", 0.5),
    ]
    assert len({r.key for r in runs}) == 4
    again = RunConfig.from_dict(runs[1].config.to_dict())
    assert run_key(again) == runs[1].key, "the key is of the config, not of the object"
    # A key does not depend on the process (no hash(), no dict order).
    code = (
        "from replearn.runs.config import RunConfig; from replearn.sweep import run_key; "
        "print(run_key(RunConfig(controller='pd-feedforward', trials=2, gains={'beta': 0.5})))"
    )
    env = os.environ | {"PYTHONPATH": str(REPO), "PYTHONHASHSEED": "123"}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == runs[1].key


def test_random_draws_are_seeded_and_in_range():
    data = {
        "base": {"controller": "pd-feedforward", "trials": 2},
        "grid": {"robot": ["two_link_ch4", "two_link_ch8"]},
        "random": {"draws": 5, "seed": 7, "model_error": [0.0, 0.3], "gains.beta": [0.1, 1.5]},
    }
    spec = load_spec(data)
    runs = spec.runs()
    assert len(runs) == 10, "every grid point with every draw"
    assert [r.key for r in runs] == [r.key for r in load_spec(data).runs()], "seeded"
    for r in runs:
        assert 0.0 <= r.config.model_error <= 0.3
        assert 0.1 <= r.config.gains["beta"] <= 1.5
    # the same draws on both robots
    assert [r.values["model_error"] for r in runs[:5]] == [
        r.values["model_error"] for r in runs[5:]
    ]
    other = load_spec(data | {"random": data["random"] | {"seed": 8}}).runs()
    assert [r.key for r in other] != [r.key for r in runs]


def test_random_integer_field_draws_whole_numbers():
    spec = load_spec(
        {
            "base": {"controller": "pd-feedforward"},
            "random": {"draws": 6, "seed": 3, "trials": [2, 4]},
        }
    )
    values = [r.config.trials for r in spec.runs()]
    assert all(isinstance(v, int) and 2 <= v <= 4 for v in values)


def test_plant_axes_change_the_plant():
    base = RunConfig(controller="pd-feedforward", trials=2)
    wall = apply(base, {"wall": "x>0.7", "force": 5.0})
    assert (wall.plant.kind, wall.plant.spec, wall.plant.force) == ("wall", "x>0.7", 5.0)
    rigid = apply(
        RunConfig(controller="pd-feedforward", plant={"kind": "wall", "spec": "x>0.7"}),
        {"wall": False},
    )
    assert rigid.plant.kind == "rigid"


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("[base]\ntrials = 2\n[grid]\nspeed = [1, 2]\n", "'speed' is not a field to vary"),
        ("[base]\ntrials = 2\n[grid]\nmodel_error = [0.1, 2.0]\n", "model_error=2.0"),
        ("[base]\ntrials = 2\n[grid]\nmodel_error = []\n", "non-empty list"),
        ("[base]\ntrials = 2\n", "nothing to vary"),
        ("[base]\ntrials = 0\n[grid]\nseed = [1]\n", "[base]"),
        ("[base]\n[random]\ndraws = 3\nmodel_error = [0.5, 0.1]\n", "low <= high"),
        ("[base]\n[random]\nmodel_error = [0.1, 0.5]\n", "draws = N"),
        ("[base]\n[grid]\nseed = [1]\n[extra]\nx = 1\n", "unknown table"),
        ("[base]\n[grid]\nseed = [1]\n[sweep]\nbatch = 0\n", "[sweep] batch is a whole"),
        ("[base]\n[grid]\nseed = [1]\n[sweep]\nfast_dynamics = 1\n", "true or false"),
        ("[base]\n[grid]\nseed = [1]\n[sweep]\nworkers = 2\n", "[sweep] has no setting"),
        ("[base\n", "not valid TOML"),
    ],
)
def test_a_bad_spec_is_one_line_and_exit_2(tmp_path, capsys, text, says):
    spec = write(tmp_path, text)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o.parquet"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("replearn: error: sweep") and err.count("\n") == 1, err
    assert says in err
    assert not (tmp_path / "o.parquet").exists(), "checked before anything is made"


def test_another_spec_on_the_same_out_is_refused(tmp_path, capsys):
    out = tmp_path / "o.parquet"
    one = write(tmp_path, "[base]\ntrials = 2\n[grid]\nseed = [1, 2]\n", "one.toml")
    two = write(tmp_path, "[base]\ntrials = 2\n[grid]\nseed = [1, 3]\n", "two.toml")
    SweepStore(out, load_spec(one)).close()
    assert main(["sweep", str(two), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "holds the results of another sweep spec" in err and str(one) in err
    # The same spec written otherwise (comments, order) is the same sweep.
    same = write(tmp_path, "# again\n[grid]\nseed = [1, 2]\n[base]\ntrials = 2\n", "same.toml")
    SweepStore(out, load_spec(same)).close()


def test_the_sweep_table_says_how_not_which_runs():
    grid = {"base": {"trials": 2}, "grid": {"seed": [1, 2]}}
    plain = load_spec(grid)
    tuned = load_spec(grid | {"sweep": {"batch": 8, "fast_dynamics": True}})
    assert (plain.batch, plain.fast_dynamics) == (None, None)
    assert (tuned.batch, tuned.fast_dynamics) == (8, True)
    assert tuned.fingerprint() == plain.fingerprint(), "the same runs: the same sweep"
    assert [r.key for r in tuned.runs()] == [r.key for r in plain.runs()]


def test_one_writer_at_a_time(tmp_path):
    spec = load_spec({"base": {"trials": 2}, "grid": {"seed": [1]}})
    with SweepStore(tmp_path / "o.parquet", spec):
        with pytest.raises(ReplearnError, match="another sweep is writing it"):
            SweepStore(tmp_path / "o.parquet", spec)


def test_an_exception_is_a_row_with_its_type_and_traceback(tmp_path, monkeypatch):
    import replearn.runs.api

    def broken(config, **kwargs):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(replearn.runs.api, "execute", broken)
    spec = load_spec({"base": {"trials": 2}, "grid": {"seed": [1]}})
    outcome = run_one(spec.runs()[0].config.to_dict())
    assert outcome["status"] == "exception"
    assert outcome["error_type"] == "ZeroDivisionError"
    assert outcome["error"] == "ZeroDivisionError: a bug"
    assert "Traceback" in outcome["traceback"] and "broken" in outcome["traceback"]
    with SweepStore(tmp_path / "o.parquet", spec) as store:
        store.write([store.layout.row(store.runs[0], outcome)])
        (row,) = store.table().to_pylist()
    assert row["status"] == "exception" and row["rms_error"] is None and row["trials_done"] == 0


# -- on a real cluster -------------------------------------------------------------------------
def test_sweep_on_a_cluster_matches_each_run_alone(cluster, tmp_path, capsys):
    """The must-show: 12 runs through --scheduler, each row equal to replearn.run alone."""
    c, _ = cluster
    spec = write(tmp_path, SPEC_12)
    out = tmp_path / "beta.parquet"
    plot = tmp_path / "beta.png"
    code = main(
        [
            "sweep",
            str(spec),
            "--out",
            str(out),
            "--scheduler",
            c.scheduler_address,
            "--plot",
            str(plot),
        ]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "12 runs in" in captured.out and "12 complete" in captured.out
    assert "12/12" in captured.err, "the tqdm bar on stderr"
    assert plot.stat().st_size > 0
    table = pq.read_table(out)  # the folder is one Parquet dataset
    assert table.num_rows == 12
    got = rows(table)
    assert len({r["key"] for r in got}) == 12
    expected = load_spec(spec).runs()
    for row, run in zip(got, expected, strict=True):
        assert row["key"] == run.key
        config = RunConfig.from_dict(json.loads(row["config"]))
        assert config == run.config
        assert (row["gains.beta"], row["model_error"], row["seed"]) == (
            run.values["gains.beta"],
            run.values["model_error"],
            run.values["seed"],
        )
        alone = replearn.run(config)
        assert row["status"] == "complete" and row["error"] is None
        assert row["rms_error"] == alone.series("rms_error"), "exactly the same figures"
        assert row["max_abs_error"] == alone.series("max_abs_error")
        assert row["trial"] == [1, 2, 3]
        assert (
            row["ratio_last_first"] == alone.series("rms_error")[-1] / alone.series("rms_error")[0]
        )
        assert row["plant.kind"] == "rigid" and row["mean_abs_force_error"] is None
    # the seed matters (noise): the two seeds of one setting differ
    assert got[0]["rms_error"] != got[1]["rms_error"]

    # Started again: nothing to do.
    assert (
        main(["sweep", str(spec), "--out", str(out), "--scheduler", c.scheduler_address, "--quiet"])
        == 0
    )
    assert "0 run now, 12 already done" in capsys.readouterr().out
    assert pq.read_table(out).num_rows == 12

    # The figure from Python: one line per robot over each axis.
    fig = open_sweep(out).plot(tmp_path / "again.svg")
    gids = {line.get_gid() for ax in fig.axes for line in ax.lines}
    assert gids == {f"ratio_{a}_two_link_ch4" for a in ("gains.beta", "model_error", "seed")}


#: 6 runs that batch (one robot, pd-feedforward): beta x seed, noise on.
SPEC_BATCH = """
[base]
robot = "two_link_ch4"
controller = "pd-feedforward"
trials = 3
duration = 0.3
noise = true

[grid]
gains.beta = [0.3, 0.6, 0.9]
seed = [0, 1]
"""

#: columns of per-trial figures (float lists) that rounding may change.
FIGURES = (
    "rms_error", "max_abs_error", "rms_velocity_error", "abs_sum_error",
    "abs_sum_velocity_error", "feedback_share", "rms_command",
)  # fmt: skip


def test_batch_and_fast_dynamics_options(cluster, tmp_path, capsys, monkeypatch):
    """--batch 1 gives the default's rows exactly; --fast-dynamics equal within 1e-9."""
    import replearn.sweep.runner as runner

    c, _ = cluster
    sizes = []
    real_plan = runner.plan

    def spy(todo, size, workers=1):
        sizes.append(size)
        return real_plan(todo, size, workers)

    monkeypatch.setattr(runner, "plan", spy)
    spec = write(tmp_path, SPEC_BATCH)

    def sweep(name, *flags, spec=spec):
        out = tmp_path / name
        argv = ["sweep", str(spec), "--out", str(out), "--scheduler", c.scheduler_address]
        assert main([*argv, "--quiet", *flags]) == 0
        assert "6 complete" in capsys.readouterr().out
        return rows(pq.read_table(out))

    default = sweep("default.parquet")
    single = sweep("single.parquet", "--batch", "1")
    fast = sweep("fast.parquet", "--fast-dynamics")
    assert sizes == [runner.DEFAULT_BATCH, 1, runner.DEFAULT_BATCH]
    assert single == default, "one run per task: the same rows, bit for bit"
    assert all(r["status"] == "complete" for r in default)
    alone = replearn.run(RunConfig.from_dict(json.loads(default[0]["config"])))
    assert default[0]["rms_error"] == alone.series("rms_error"), "the default is exact"
    assert close(fast, default) <= 1e-9
    assert fast != default, "abaInParallel ran (it differs by rounding)"

    # The spec's [sweep] table: its batch and fast_dynamics, the flags over them.
    tuned = write(tmp_path, SPEC_BATCH + "\n[sweep]\nbatch = 2\nfast_dynamics = true\n", "t.toml")
    from_table = sweep("tuned.parquet", spec=tuned)
    assert sizes[-1] == 2 and from_table != default and close(from_table, default) <= 1e-9
    flagged = sweep("flagged.parquet", "--batch", "3", "--no-fast-dynamics", spec=tuned)
    assert sizes[-1] == 3 and flagged == default


def close(got, ref):
    """The largest difference of the per-trial figures; every other column equal."""
    differ = 0.0
    other = lambda r: {k: v for k, v in r.items() if k not in (*FIGURES, "ratio_last_first")}  # noqa: E731
    for g, r in zip(got, ref, strict=True):
        assert other(g) == other(r)
        assert g["ratio_last_first"] == pytest.approx(r["ratio_last_first"], rel=1e-9, abs=0)
        for k in FIGURES:
            assert len(g[k]) == len(r[k]) == 3
            differ = max(differ, *(abs(a - b) for a, b in zip(g[k], r[k], strict=True)))
    return differ


def test_a_failing_run_is_an_error_row(cluster, tmp_path, capsys):
    c, _ = cluster
    spec = write(
        tmp_path,
        '[base]\ncontroller = "pd-feedforward"\ntrials = 2\nduration = 0.2\n'
        '[grid]\nrobot = ["two_link_ch4", "no_such_robot"]\n',
    )
    out = tmp_path / "o.parquet"
    code = main(
        ["sweep", str(spec), "--out", str(out), "--scheduler", c.scheduler_address, "--quiet"]
    )
    stdout = capsys.readouterr().out
    assert code == 0
    ok, bad = rows(pq.read_table(out))
    assert ok["status"] == "complete" and len(ok["rms_error"]) == 2
    assert bad["status"] == "error" and bad["error_type"] == "ReplearnError"
    assert "unknown robot 'no_such_robot'" in bad["error"]
    assert bad["rms_error"] is None and bad["trials_done"] == 0
    assert "1 complete, 1 error" in stdout and "failures by type: ReplearnError 1" in stdout
    assert "no_such_robot" in stdout, "the failure is said, not only counted"


def sweep_subprocess(spec, out, address) -> tuple[dict, list[str]]:
    """The environment and command line of `replearn sweep SPEC --out OUT` on a cluster."""
    env = os.environ | {
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    }
    command = [sys.executable, "-m", "replearn.cli", "sweep", str(spec), "--out", str(out)]
    return env, [*command, "--scheduler", address, "--quiet"]


@pytest.mark.slow  # a sweep killed and started again through the scheduler: a minute
def test_killed_sweep_started_again_equals_an_uninterrupted_one(cluster, tmp_path):
    c, client = cluster
    spec = write(tmp_path, SPEC_KILL)
    out = tmp_path / "killed.parquet"
    env, command = sweep_subprocess(spec, out, c.scheduler_address)
    proc = subprocess.Popen(
        command,
        env=env,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 60
    try:
        while len(list(out.glob("part-*.parquet"))) < 3:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no rows within 60 s"
            time.sleep(0.01)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep's own process group
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    before = pq.read_table(out).num_rows
    print(f"killed with {before} of 24 rows on disk")
    assert 0 < before < 24, f"killed halfway ({before} rows on disk)"

    again = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert f"{24 - before} run now, {before} already done" in again.stdout

    resumed = pq.read_table(out)
    keys = resumed.column("key").to_pylist()
    assert len(keys) == 24 == len(set(keys)), "no run lost, none twice"
    reference = run_sweep(spec, tmp_path / "whole.parquet", client=client, progress=False)
    assert reference.ran == 24
    assert rows(resumed) == rows(reference.table()), "row for row the same"


def test_local_cluster_by_default(tmp_path):
    spec = load_spec(
        {
            "base": {"controller": "pd-feedforward", "trials": 2, "duration": 0.2},
            "grid": {"gains.beta": [0.5, 1.0]},
        }
    )
    result = run_sweep(spec, tmp_path / "o.parquet", workers=1, progress=False)
    assert (result.ran, result.skipped, result.total) == (2, 0, 2)
    assert result.counts() == {"complete": 2}
    with pytest.raises(ReplearnError, match="give one of --scheduler"):
        run_sweep(spec, tmp_path / "o.parquet", scheduler="tcp://127.0.0.1:1", workers=2)


@pytest.mark.slow
def test_killed_again_and_again_at_random_moments(cluster, tmp_path):
    """SIGKILL at random moments (running, writing) four times, then a start that finishes."""
    import random

    c, client = cluster
    spec = write(tmp_path, SPEC_KILL)
    out = tmp_path / "killed.parquet"
    env, command = sweep_subprocess(spec, out, c.scheduler_address)
    rng = random.Random(1)
    on_disk = []
    for _ in range(4):  # four starts, each killed at a random moment once it wrote a batch
        parts = len(list(out.glob("part-*.parquet")))
        proc = subprocess.Popen(
            command,
            env=env,
            start_new_session=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 60
        while len(list(out.glob("part-*.parquet"))) == parts and proc.poll() is None:
            assert time.monotonic() < deadline, "no new rows within 60 s"
            time.sleep(0.005)
        time.sleep(rng.uniform(0.0, 0.3))  # running, writing or closing
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        on_disk.append(len(SweepStore(out, write=False).done_keys()))
    print(f"rows on disk after each killed start: {on_disk}")
    assert on_disk == sorted(on_disk), "rows are never lost"
    last = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
    assert last.returncode == 0, last.stderr
    resumed = pq.read_table(out)
    assert resumed.num_rows == 24 == len(set(resumed.column("key").to_pylist()))
    reference = run_sweep(spec, tmp_path / "whole.parquet", client=client, progress=False)
    assert rows(resumed) == rows(reference.table())


def test_what_a_trial_records_beside_the_figures_is_kept():
    config = RunConfig(controller="pd-feedforward", trials=3, duration=0.2, payload_variation=0.1)
    outcome = run_one(config.to_dict())
    assert outcome["status"] == "complete" and outcome["trials_done"] == 3
    extras = json.loads(outcome["trial_extras"])
    assert [e["payload_change_kg"] for e in extras] == [
        t["payload_change_kg"] for t in replearn.run(config).to_dict()["trials"]
    ]


@pytest.mark.parametrize(
    ("sig", "code", "word"),
    [
        (signal.SIGTERM, 143, "terminated"),
        pytest.param(signal.SIGINT, 130, "interrupted", marks=pytest.mark.slow),
    ],
)
def test_sigterm_or_ctrl_c_keeps_the_finished_rows_and_says_so(cluster, tmp_path, sig, code, word):
    c, _ = cluster
    spec = write(tmp_path, SPEC_KILL)
    out = tmp_path / "t.parquet"
    env, command = sweep_subprocess(spec, out, c.scheduler_address)
    proc = subprocess.Popen(
        command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 60
    while not list(out.glob("part-*.parquet")):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.01)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    kept = pq.read_table(out).num_rows
    assert f"replearn: {word}; {kept} of 24 runs kept in {out}" in err
