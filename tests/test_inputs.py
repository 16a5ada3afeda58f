"""Nothing lost, nothing silently misread: every reader behind one wall, inputs never outputs,
sizes capped before work, writes that cannot lose the run, the Python API's arguments."""

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest

import replearn
from replearn.cli import main
from replearn.errors import ReplearnError
from replearn.runs.config import RunConfig, load_config

PD = ["--controller", "pd-feedforward"]
QUICK = ["--trials", "2", "--duration", "0.5", "--quiet"]
JOINTS = ("joint1", "joint2")  # two_link_ch4's


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("replearn: error: "), err
    return err[0]


def motion_rows(n=51):
    t = np.arange(n) * 0.01
    return t, np.column_stack([0.2 * np.sin(2 * t), 0.1 * np.sin(3 * t)])


def write_motion_csv(path, header="t,joint1,joint2", extra=None):
    t, q = motion_rows()
    cols = [t, q] if extra is None else [t, q, extra]
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=header, comments="")
    return path


@pytest.fixture
def files(tmp_path, monkeypatch):
    """A folder with a motion (CSV, NPZ), a config, a memory and a trial log of two_link_ch4."""
    monkeypatch.chdir(tmp_path)
    write_motion_csv(Path("m.csv"))
    t, q = motion_rows()
    np.savez("n.npz", t=t, q=q)
    Path("c.toml").write_text('controller = "pd-feedforward"\ntrials = 2\nduration = 0.5\n')
    h = replearn.run(controller="pd-feedforward", trials=1, duration=0.5, save_memory="mem.npz")
    tr = h.trials[0]
    u = np.vstack([tr.u, np.zeros((1, 2))])
    head = ",".join(["t"] + [f"{p}_{n}" for p in ("q", "dq", "u") for n in JOINTS])
    rows = np.column_stack([tr.t, tr.q, tr.v, u])
    np.savetxt("log.csv", rows, delimiter=",", header=head, comments="", fmt="%.17g")
    os.link("c.toml", "hard.toml")
    os.symlink("c.toml", "sym.toml")
    Path("sub").mkdir()
    return tmp_path


# -- 1. inputs are never outputs ---------------------------------------------------------------
CLASHES = [
    (["run", *PD, *QUICK, "--motion", "m.csv", "--export-feedforward", "m.csv"], "m.csv",
     "--export-feedforward m.csv is the input file of --motion"),
    (["run", *PD, *QUICK, "--motion", "n.npz", "--save-memory", "n.npz"], "n.npz",
     "--save-memory n.npz is the input file of --motion"),
    (["run", "--config", "c.toml", "--quiet", "--json", "c.toml"], "c.toml",
     "--json c.toml is the input file of --config"),
    (["run", *PD, *QUICK, "--memory", "mem.npz", "--json", "mem.npz"], "mem.npz",
     "--json mem.npz is the input file of --memory"),
    (["run", *PD, *QUICK, "--memory", "mem.npz", "--save-memory", "mem.npz"], "mem.npz",
     "--save-memory mem.npz is the input file of --memory"),
    (["run", "--config", "c.toml", "--quiet", "--json", "hard.toml"], "c.toml",
     "--json hard.toml is the input file of --config (c.toml)"),
    (["run", "--config", "c.toml", "--quiet", "--json", "sym.toml"], "c.toml",
     "--json sym.toml is the input file of --config (c.toml)"),
    (["run", "--config", "c.toml", "--quiet", "--json", "sub/../c.toml"], "c.toml",
     "is the input file of --config"),
    (["run", *PD, *QUICK, "--motion", "m.csv", "--plot", "x.png", "--export-feedforward",
      "sub/../m.csv"], "m.csv", "is the input file of --motion"),
    (["run", *PD, *QUICK, "--json", "o.csv", "--export-feedforward", "o.csv"], None,
     "--export-feedforward o.csv and --json o.csv are one file"),
    (["learn", "--config", "c.toml", "--out", "c.toml"], "c.toml",
     "--out c.toml is the input file of --config"),
    (["learn", "--config", "c.toml", "--trial", "log.csv", "--out", "log.csv"], "log.csv",
     "--out log.csv is the input file of --trial"),
    (["learn", "--config", "c.toml", "--memory", "mem.npz", "--save-memory", "mem.npz"],
     "mem.npz", "--save-memory mem.npz is the input file of --memory"),
    (["learn", "--config", "c.toml", "--trial", "log.csv", "--save-memory", "hard.toml"],
     "c.toml", "--save-memory hard.toml is the input file of --config"),
]  # fmt: skip


@pytest.mark.parametrize(("argv", "kept", "said"), CLASHES)
def test_an_output_that_is_an_input_is_refused_before_anything(files, capsys, argv, kept, said):
    before = {p.name: p.read_bytes() for p in files.iterdir() if p.is_file()}
    started = time.perf_counter()
    assert main(argv) == 2
    assert said in one_line_error(capsys)
    assert time.perf_counter() - started < 5, "refused before the first trial"
    after = {p.name: p.read_bytes() for p in files.iterdir() if p.is_file()}
    assert after == before, "nothing written, the input's bytes unchanged"
    if kept is not None:
        assert (files / kept).read_bytes() == before[kept]


def test_the_python_api_refuses_an_output_that_is_its_motion(files):
    before = Path("m.csv").read_bytes()
    with pytest.raises(ReplearnError, match="is the input file of --motion"):
        replearn.run(controller="pd-feedforward", motion="m.csv", export_feedforward="m.csv")
    assert Path("m.csv").read_bytes() == before


def test_a_urdf_a_spec_and_its_motion_are_inputs(files, capsys):
    from replearn.model.loading import load_robot

    urdf = Path(load_robot("two_link_ch4").source).read_text()
    Path("arm.urdf").write_text(urdf)
    assert main(["run", "arm.urdf", *QUICK, "--json", "arm.urdf"]) == 2
    assert "--json arm.urdf is the input file of the robot" in one_line_error(capsys)
    assert main(["reproduce", "ch4", "--robot", "arm.urdf", "--html", "arm.urdf"]) == 2
    assert "--html arm.urdf is the input file of --robot" in one_line_error(capsys)
    spec = Path("s.toml")
    spec.write_text('[base]\nmotion = "m.csv"\n[grid]\nseed = [1]\n')
    pytest.importorskip("dask.distributed")
    assert main(["sweep", "s.toml", "--out", "m.csv"]) == 2
    assert "--out m.csv is the input file of --motion" in one_line_error(capsys)
    assert Path("arm.urdf").read_text() == urdf and spec.exists()


# -- 2. readers behind one wall ----------------------------------------------------------------
def _deep_json(n):
    return "[" * n + "]" * n


CONFIG_CASES = [
    ("bad.toml", "[plant]\ncolour = 1\n", "[plant] has no key 'colour'"),
    ("bad.toml", "lock = 5\n", "lock takes joint names"),
    ("bad.toml", b"\x00\xff\xfe\x81garbage", "a NUL byte at line 1, column 1"),
    ("bad.toml", b"trials = 2\n\xff\n", "not UTF-8 text (byte 0xff at line 2, column 1)"),
    ("bad.toml", "trials = 2\n".encode("utf-16"), "UTF-16 text"),
    ("bad.toml", "trials = 2\n".encode("utf-32"), "UTF-32 text"),
    ("bad.json", _deep_json(100_000), "nested too deep"),
    ("bad.toml", "x = " + _deep_json(3000) + "\n", "nested too deep"),
    ("bad.toml", "modle_error = 0.1\n", "unknown field 'modle_error'. Did you mean 'model_error'?"),
    ("bad.toml", "trails = 3\n", "Did you mean 'trials'?"),
    ("bad.toml", 'version = "1"\n', "version is the whole number 2"),
    ("bad.toml", "version = 9\n", "layout version 9; this replearn reads versions 1 and 2"),
    ("bad.yaml", "trials: 2\n", "a config is TOML or JSON by its suffix"),
    ("bad.json", '{"trials": 2, "trials": 3}', "the key 'trials' is given twice"),
    ("bad.json", '{"trials": 2,\n "dt": }', "not valid JSON at line 2, column 8"),
    ("bad.json", "[1, 2]", "must hold a table of fields"),
    ("bad.toml", "[plant]\nkind = []\n", "a plant's kind is a word"),
    ("bad.toml", "seed = " + "9" * 5000 + "\n", "not valid TOML"),
    ("bad.toml", "robot = \n", "not valid TOML"),
]


@pytest.mark.parametrize(("name", "content", "said"), CONFIG_CASES)
def test_a_bad_config_file_is_one_line_naming_the_file(tmp_path, capsys, name, content, said):
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    assert main(["run", "--config", str(path), "--quiet"]) == 2
    line = one_line_error(capsys)
    assert said in line and str(path) in line, line


def test_a_utf8_config_with_a_byte_order_mark_is_read(tmp_path):
    path = tmp_path / "c.toml"
    path.write_bytes(b"\xef\xbb\xbftrials = 3\n")
    assert load_config(path).trials == 3


@pytest.mark.parametrize(
    ("call", "said"),
    [
        (lambda: RunConfig().with_changes(colour=1), "no field 'colour'"),
        (lambda: RunConfig().with_changes(trails=1), "Did you mean 'trials'?"),
        (lambda: RunConfig.from_dict(None), "a config is a table of fields"),
        (lambda: RunConfig.from_dict([1]), "got list [1]"),
        (lambda: RunConfig.from_dict({1: 2}), "unknown field '1'"),
        (lambda: RunConfig.from_dict({"version": True}), "version is the whole number 2"),
        (lambda: RunConfig(plant={"kind": "rigid", "colour": 1}), "[plant] has no key"),
        (lambda: load_config(5), "--config takes a path (str or Path); got int 5"),
        (lambda: load_config(None), "got NoneType"),
        (lambda: load_config("."), "a config is TOML or JSON"),
    ],
)
def test_config_reader_calls_from_python_are_one_line(call, said):
    with pytest.raises(ReplearnError) as info:
        call()
    assert said in str(info.value) and "\n" not in str(info.value)


def _npz(path, **arrays):
    np.savez(path, **arrays)
    return path


def motion_cases(tmp):
    """(file, what the one line says) for motion files that are misread or crash today."""
    t, q = motion_rows()
    np.save(tmp / "arr.npy", q)
    os.replace(tmp / "arr.npy", tmp / "npy.npz")
    full = _npz(tmp / "full.npz", t=t, q=q).read_bytes()
    (tmp / "trunc.npz").write_bytes(full[: len(full) // 2])
    (tmp / "cut.npz").write_bytes(full[:-30])
    (tmp / "empty.npz").write_bytes(b"")
    (tmp / "bom.bad.csv").write_bytes("\ufefft,joint1\n0,0\n".encode("utf-16"))
    nan = write_motion_csv(tmp / "nan.csv").read_text().splitlines()
    cells = nan[10].split(",")
    cells[2] = "nan"
    nan[10] = ",".join(cells)
    (tmp / "nan.csv").write_text("\n".join(nan) + "\n")
    way = 'joints = ["joint1", "joint2"]\n'
    cases = [
        (tmp / "npy.npz", "a single .npy array named .npz"),
        (tmp / "trunc.npz", "cannot be read as NPZ"),
        (tmp / "cut.npz", "cannot be read as NPZ"),
        (tmp / "empty.npz", "the file is empty (0 bytes)"),
        (_npz(tmp / "va.npz", t=t, q=q, v=q), "it has 'v' but no 'a'"),
        (_npz(tmp / "c.npz", t=t, q=q + 1j), "'q' holds complex numbers"),
        (_npz(tmp / "s.npz", t=t, q=q.astype(str)), "'q' holds text"),
        (_npz(tmp / "o.npz", t=t, q=q, qd=q), "the array 'qd' is not part of a motion"),
        (_npz(tmp / "nq.npz", t=t, q=_with(q, (7, 1), np.inf)), "'q' has inf at sample 7, col"),
        (_npz(tmp / "j.npz", t=t, q=q, joints=np.array(["joint1", "joint1"])), "named twice"),
        (_npz(tmp / "vs.npz", t=t, q=q, v=q[:-1], a=q[:-1]), "'v' has shape (50, 2)"),
        (_npz(tmp / "long.npz", t=_with(t, -1, 1e9), q=q), "above the cap"),
        (write_motion_csv(tmp / "dup.csv", "t,joint1,joint2,joint2", q[:, 1]),
         "line 1: the column 'joint2' is named twice (columns 3 and 4)"),
        (tmp / "nan.csv", "nan.csv line 11 (row 10), column 'joint2': 'nan' is not a finite"),
        (tmp / "bom.bad.csv", "UTF-16 text"),
        (_text(tmp / "bin.csv", b"\x00\xff\xfe\x81garbage"), "a NUL byte"),
        (_text(tmp / "r.csv", "t,joint1,joint2\n0,0,0\n0.1,0\n"), "line 3: 2 values for the 3"),
        (_text(tmp / "e.csv", "# only a comment\n\n"), "the file is empty"),
        (_text(tmp / "h.csv", "t,joint1,joint2\n"), "a header and no rows"),
        (_text(tmp / "x.csv", "t,,joint2\n0,0,0\n"), "column 2 of the header has no name"),
        (_text(tmp / "nan.toml", way + "waypoints = [[0, 0], [nan, 0.1]]\n"), "row 2, value 1"),
        (_text(tmp / "rag.toml", way + "waypoints = [[0, 0], [0.1]]\n"), "row 2 has 1 value"),
        (_text(tmp / "str.toml", way + 'waypoints = [["a", "b"], [0, 0]]\n'), "is 'a'"),
        (_text(tmp / "flat.toml", way + "waypoints = [0, 1]\n"), "row 1 is 0, not a list"),
        (_text(tmp / "vs.toml", way + "waypoints = [[0, 0], [0.2, 0.1]]\nvelocity_scal = 0.1\n"),
         "unknown key 'velocity_scal'. Did you mean 'velocity_scale'?"),
        (_text(tmp / "sc.toml", way + 'waypoints = [[0, 0], [0.2, 0]]\nvelocity_scale = "x"\n'),
         "velocity_scale is the fraction"),
        (_text(tmp / "jn.toml", 'joints = "joint1"\nwaypoints = [[0, 0], [0.2, 0]]\n'),
         "'joints' is a list of joint names"),
        (_text(tmp / "m.yaml", "t: 0\n"), "a motion file is .csv, .npz or .toml"),
        (tmp / "none.csv", "no file"),
        (tmp, "a motion file is"),
    ]  # fmt: skip
    return cases


def _with(a, at, value):
    a = a.copy()
    a[at] = value
    return a


def _text(path, content):
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return path


def test_every_bad_motion_file_is_one_line_naming_the_file(tmp_path):
    from replearn.model.loading import load_robot
    from replearn.motion.files import read_motion

    robot = load_robot("two_link_ch4")
    for path, said in motion_cases(tmp_path):
        with pytest.raises(ReplearnError) as info:
            read_motion(path, robot, 1e-3)
        message = str(info.value)
        assert said in message and "\n" not in message, (path.name, message)
        assert str(path) in message, (path.name, message)


def test_a_utf8_byte_order_mark_is_not_part_of_the_first_column(tmp_path):
    from replearn.model.loading import load_robot
    from replearn.motion.files import read_motion

    robot = load_robot("two_link_ch4")
    plain = write_motion_csv(tmp_path / "m.csv")
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    a, _ = read_motion(plain, robot, 1e-3)
    b, _ = read_motion(bom, robot, 1e-3)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.a, b.a)


def test_an_npz_motion_with_v_and_a_on_its_grid_is_taken_as_given(tmp_path):
    from replearn.model.loading import load_robot
    from replearn.motion.files import read_motion

    t = np.arange(101) * 1e-3
    q = np.column_stack([np.sin(t), np.cos(t)])
    v = np.column_stack([np.cos(t), -np.sin(t)])
    path = _npz(tmp_path / "m.npz", t=t, q=q, v=v, a=-q, joints=np.array(["joint2", "joint1"]))
    traj, notes = read_motion(path, load_robot("two_link_ch4"), 1e-3)
    assert notes.method == "given"
    np.testing.assert_array_equal(traj.q, q[:, ::-1])  # joints named in another order


def memory_cases(tmp, good):
    with np.load(good) as z:
        arrays = {k: z[k] for k in z.files}
    data = good.read_bytes()
    (tmp / "trunc.npz").write_bytes(data[: len(data) // 2])
    (tmp / "empty.npz").write_bytes(b"")
    np.save(tmp / "a.npy", np.zeros(3))
    os.replace(tmp / "a.npy", tmp / "npy.npz")
    key = next(k for k in arrays if k.startswith("memory/"))
    return [
        (tmp / "trunc.npz", "cannot be read as NPZ"),
        (tmp / "empty.npz", "the file is empty (0 bytes)"),
        (tmp / "npy.npz", "a single .npy array named .npz"),
        (
            _npz(tmp / "m1.npz", **(arrays | {"meta": np.array("{not json")})),
            "'meta' is not a JSON",
        ),
        (_npz(tmp / "m2.npz", **(arrays | {"meta": np.array("[1, 2]")})), "'meta' is not a JSON"),
        (_npz(tmp / "m3.npz", **(arrays | {"meta": np.arange(3)})), "'meta' is not text"),
        (_npz(tmp / "v.npz", **(arrays | {"version": np.array("1")})), "'version' is not a whole"),
        (_npz(tmp / "v2.npz", **(arrays | {"version": np.array(2)})), "layout version 2"),
        (_npz(tmp / "n.npz", **(arrays | {key: arrays[key] * np.nan})), "holds NaN or inf"),
        (_npz(tmp / "s.npz", **(arrays | {key: arrays[key].astype(str)})), "not numbers"),
        (_npz(tmp / "x.npz", q=np.zeros(2)), "not a replearn memory"),
        (tmp / "nothing.npz", "no file"),
    ]


def test_every_bad_memory_file_is_one_line_naming_the_file(tmp_path):
    from replearn.controllers.memory import read_memory

    good = tmp_path / "good.npz"
    replearn.run(controller="pd-feedforward", trials=1, duration=0.3, save_memory=good)
    for path, said in memory_cases(tmp_path, good):
        with pytest.raises(ReplearnError) as info:
            read_memory(path)
        message = str(info.value)
        assert said in message and "\n" not in message and str(path) in message, message
    read_memory(good)  # the good one still reads


def test_a_pickled_object_in_an_npz_is_never_loaded(tmp_path):
    from replearn.controllers.memory import read_memory

    path = tmp_path / "p.npz"
    np.savez(path, version=np.array(1), meta=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ReplearnError, match="holds Python objects"):
        read_memory(path)


def test_a_memory_whose_fingerprint_was_changed_is_refused(tmp_path):
    good = tmp_path / "good.npz"
    kw = dict(controller="pd-feedforward", duration=0.3)
    replearn.run(trials=1, save_memory=good, **kw)
    with np.load(good) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    for change, said in (({"dt": "fast"}, "dt"), ({"trials": "2"}, "'trials' is")):
        bad = _npz(tmp_path / "bad.npz", **(arrays | {"meta": np.array(json.dumps(meta | change))}))
        with pytest.raises(ReplearnError, match=said):
            replearn.run(trials=1, memory=str(bad), **kw)


def test_a_memory_of_another_robot_is_refused_before_the_check(tmp_path, capsys):
    """``replearn run`` says nothing of the law (its check) before refusing the memory."""
    other = tmp_path / "ch8.npz"
    kw = dict(controller="pd-feedforward", duration=0.3)
    replearn.run("two_link_ch8", trials=1, save_memory=other, **kw)
    capsys.readouterr()
    argv = ["run", "two_link_ch4", "--controller", "pd-feedforward", "--duration", "0.3"]
    assert main([*argv, "--memory", str(other)]) == 2
    out, err = capsys.readouterr()
    assert "check:" not in out + err, out
    line = err.strip()
    assert "\n" not in line and "learnt for robot 'two_link_ch8'" in line, line


LOG = "t,q_joint1,q_joint2,dq_joint1,dq_joint2,u_joint1,u_joint2"


@pytest.mark.parametrize(
    ("content", "said"),
    [
        (LOG + ",q_joint1\n", "the column 'q_joint1' is named twice"),
        (LOG.replace("dq_joint2", "dq_joitn2") + "\n0,0,0,0,0,0,0\n", "Did you mean 'dq_joint2'"),
        (LOG.replace("joint2", "elbow") + "\n0,0,0,0,0,0,0\n", "joints are joint1, joint2."),
        (LOG + "\n0,0,0,0,0,0\n", "line 2: 6 values for the 7 columns"),
        (LOG + "\n0,0,0,0,nan,0,0\n", "line 2 (row 1), column 'dq_joint2'"),
        (LOG + "\n0,0,0,0,0,0,0\n", "the sample times must increase"),
        ("\ufeff" + LOG + "\n", "a header and no rows"),
    ],
)
def test_a_bad_trial_log_is_one_line_naming_the_file(files, capsys, content, said):
    Path("bad.csv").write_text(content)
    assert main(["learn", "--config", "c.toml", "--trial", "bad.csv"]) == 2
    line = one_line_error(capsys)
    assert said in line and "bad.csv" in line, line


def test_learn_says_the_error_in_the_joints_units(tmp_path, capsys):
    """A slide's error is in m: a robot with one says rad|m, not rad."""
    slide = str(Path(__file__).parent / "data" / "slide_arm.urdf")
    h = replearn.run(slide, controller="pd-feedforward", trials=1, duration=0.3)
    cfg = tmp_path / "run.json"
    cfg.write_text(h.config.to_json())
    names, trial = h.true_robot.joint_names, h.trials[0]
    rows = np.column_stack([trial.t, trial.q, trial.v, np.vstack([trial.u, trial.u[-1:]])])
    head = ",".join(["t"] + [f"{p}_{n}" for p in ("q", "dq", "u") for n in names])
    log = tmp_path / "log.csv"
    np.savetxt(log, rows, delimiter=",", header=head, comments="", fmt="%.17g")
    capsys.readouterr()
    assert main(["learn", "--config", str(cfg), "--trial", str(log)]) == 0
    said = capsys.readouterr().err
    assert h.true_robot.position_unit == "rad|m"
    assert " rad|m, max " in said and said.rstrip().endswith("rad|m; learnt by pd-feedforward")


def test_a_bad_scheduler_address_is_one_line(tmp_path, capsys):
    pytest.importorskip("dask.distributed")
    spec = tmp_path / "s.toml"
    spec.write_text("[base]\ntrials = 1\n[grid]\nseed = [1]\n")
    out = tmp_path / "o.parquet"
    assert main(["sweep", str(spec), "--out", str(out), "--scheduler", "garbage"]) == 2
    assert "--scheduler garbage: not a scheduler's address" in one_line_error(capsys)
    assert not out.exists()
    from replearn.errors import ReplearnError
    from replearn.sweep.runner import run_sweep

    with pytest.raises(ReplearnError, match="not a scheduler's address"):  # from Python too
        run_sweep(str(spec), str(out), scheduler="garbage")


@pytest.mark.parametrize(
    ("text", "said"),
    [
        (b"\xff[base]\n", "not UTF-8 text"),
        ("[base]\ntrails = 1\n[grid]\nseed = [1]\n", "Did you mean 'trials'?"),
        ("[bsae]\n[grid]\nseed = [1]\n", "unknown table 'bsae'. Did you mean 'base'?"),
        ("[base]\n[grid]\nseed = [1]\n[sweep]\nbatchs = 2\n", "Did you mean 'batch'?"),
        ("x = " + _deep_json(3000), "nested too deep"),
    ],
)
def test_a_bad_sweep_spec_is_one_line(tmp_path, capsys, text, said):
    from replearn.sweep.spec import load_spec

    spec = tmp_path / "s.toml"
    spec.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(ReplearnError) as info:
        load_spec(spec)
    assert said in str(info.value) and "\n" not in str(info.value)


# -- 3. resource caps before work --------------------------------------------------------------
def _sparse(path, size):
    with open(path, "wb") as f:
        f.truncate(size)
    return path


def test_files_above_their_cap_are_refused_from_their_size(tmp_path, monkeypatch):
    """A 65 MB config and a 513 MB motion: refused by st_size, before a byte is read."""
    from replearn.model.loading import load_robot
    from replearn.motion.files import read_motion

    config = _sparse(tmp_path / "big.toml", 65 * 2**20)
    motion = _sparse(tmp_path / "big.csv", 513 * 2**20)
    log = _sparse(tmp_path / "big.npz", 513 * 2**20)
    robot = load_robot("two_link_ch4")
    opened = []
    real_open = Path.open
    monkeypatch.setattr(
        Path, "open", lambda self, *a, **k: opened.append(self) or real_open(self, *a, **k)
    )
    started = time.perf_counter()
    with pytest.raises(
        ReplearnError, match=r"is 65 MB, above the cap of 64 MB.*REPLEARN_MAX_CONFIG_MB"
    ):
        load_config(config)
    with pytest.raises(
        ReplearnError, match=r"513 MB, above the cap of 512 MB.*REPLEARN_MAX_DATA_MB"
    ):
        read_motion(motion, robot, 1e-3)
    with pytest.raises(ReplearnError, match="above the cap of 512 MB"):
        read_motion(log, robot, 1e-3)
    assert opened == [] and time.perf_counter() - started < 1.0
    # raised: the config is then read (and refused for what it holds, NUL bytes)
    monkeypatch.setenv("REPLEARN_MAX_CONFIG_MB", "100")
    with pytest.raises(ReplearnError, match="a NUL byte"):
        load_config(config)
    monkeypatch.setenv("REPLEARN_MAX_CONFIG_MB", "lots")
    with pytest.raises(ReplearnError, match="REPLEARN_MAX_CONFIG_MB='lots'"):
        load_config(config)


def test_an_npz_is_capped_by_its_arrays_unpacked(tmp_path, monkeypatch):
    """A 2 MB array compressed to a few kB: refused under a 1 MB cap before it is unpacked."""
    from replearn.controllers.memory import read_memory

    path = tmp_path / "bomb.npz"
    np.savez_compressed(path, version=np.array(1), meta=np.array("{}"), big=np.zeros(2**18))
    assert path.stat().st_size < 50_000
    monkeypatch.setenv("REPLEARN_MAX_DATA_MB", "1")
    with pytest.raises(ReplearnError, match="its content unpacked is 2 MB, above the cap of 1 MB"):
        read_memory(path)
    monkeypatch.setenv("REPLEARN_MAX_DATA_MB", "4")
    state, meta, _ = read_memory(path)
    assert meta == {} and state == {}


def test_sweep_sizes_are_capped_before_any_run_is_built(tmp_path, capsys, monkeypatch):
    import replearn.sweep.spec as spec_module
    from replearn.sweep.spec import MAX_RUNS, load_spec

    built = []
    monkeypatch.setattr(spec_module, "apply", lambda *a: built.append(a))
    started = time.perf_counter()
    grid = {"seed": list(range(1000)), "model_error": [i / 2000 for i in range(1000)]}
    with pytest.raises(
        ReplearnError, match=r"1000 x 1000 make 1000000 runs, above the cap of 100000"
    ):
        load_spec({"base": {"trials": 1}, "grid": grid})
    with pytest.raises(ReplearnError, match=r"10000000 draws make 10000000 runs"):
        load_spec({"base": {}, "random": {"draws": 10**7, "model_error": [0, 0.1]}})
    with pytest.raises(ReplearnError, match=r"2 x 3 draws make 6 runs, above the cap of 5"):
        load_spec(
            {"base": {}, "grid": {"seed": [1, 2]}, "random": {"draws": 3, "model_error": [0, 0.1]}},
            max_runs=5,
        )
    assert time.perf_counter() - started < 1.0 and built == []
    assert MAX_RUNS == 100_000
    # raised by the spec's [sweep] max_runs, or by --max-runs (which wins)
    big = {"base": {"trials": 1}, "grid": {"seed": list(range(MAX_RUNS + 1))}}
    assert load_spec(big | {"sweep": {"max_runs": MAX_RUNS + 1}}).max_runs == MAX_RUNS + 1
    assert load_spec(big, max_runs=MAX_RUNS + 1).max_runs == MAX_RUNS + 1
    with pytest.raises(ReplearnError, match="max_runs is a whole number >= 1"):
        load_spec(big | {"sweep": {"max_runs": 0}})
    spec = tmp_path / "s.toml"
    spec.write_text("[base]\ntrials = 1\n[grid]\nseed = [1, 2, 3]\n")
    pytest.importorskip("dask.distributed")
    assert main(["sweep", str(spec), "--max-runs", "2", "--quiet"]) == 2
    assert "3 make 3 runs, above the cap of 2" in one_line_error(capsys)
    assert not spec.with_suffix(".parquet").exists()


# -- 4. writes that cannot lose the run --------------------------------------------------------
def _failing(*args, **kwargs):
    raise PermissionError(13, "Permission denied")


@pytest.mark.parametrize(
    ("target", "flag"),
    [("json", "--json"), ("save_memory", "the memory to"), ("table", "the feedforward table to")],
)
def test_an_output_that_fails_at_the_end_keeps_the_table(files, capsys, monkeypatch, target, flag):
    import replearn.cli.run as cli_run
    import replearn.runs.best_files as api  # the writers of the memory and feedforward

    if target == "json":
        monkeypatch.setattr(cli_run, "write_atomically", _failing)
    elif target == "save_memory":
        monkeypatch.setattr(api, "save_memory_file", _failing)
    else:
        monkeypatch.setattr(api, "write_table", _failing)
    argv = ["run", *PD, *QUICK, "--json", "out.json", "--save-memory", "next.npz"]
    assert main([*argv, "--export-feedforward", "next.csv"]) == 2
    out, err = capsys.readouterr()
    # the check, the header, the table's head, 2 trials, what fb share is (no closing line)
    assert len(out.splitlines()) == 1 + 1 + 1 + 2 + 1, out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("replearn: error: could not write "), err
    assert flag in lines[0] and "Permission denied" in lines[0] and "2 trial(s)" in lines[0]
    written = {"json": Path("out.json"), "save_memory": Path("next.npz"), "table": Path("next.csv")}
    for name, path in written.items():
        assert path.exists() == (name != target), name  # the others are written
    if target != "json":
        assert json.loads(Path("out.json").read_text())["status"]["state"] == "complete"


def test_the_python_api_keeps_the_history_when_an_output_fails(tmp_path, monkeypatch):
    import replearn.runs.best_files as api
    from replearn.runs.outputs import OutputError

    monkeypatch.setattr(api, "write_table", _failing)
    with pytest.raises(OutputError) as info:
        replearn.run(controller="pd-feedforward", trials=2, duration=0.3,
                     export_feedforward=tmp_path / "ff.csv")  # fmt: skip
    assert len(info.value.history) == 2 and info.value.history.status == "complete"
    assert "Permission denied" in str(info.value)


def test_learn_says_which_output_it_could_not_write(files, capsys, monkeypatch):
    import replearn.controllers.memory as memory

    monkeypatch.setattr(memory, "write_atomically", _failing)
    argv = ["learn", "--config", "c.toml", "--trial", "log.csv", "--save-memory", "m2.npz"]
    assert main(argv) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("replearn: error: --save-memory m2.npz: could not write it (Permission")


def test_nothing_that_holds_nan_is_written(tmp_path):
    from replearn.controllers.memory import write_table

    with pytest.raises(ReplearnError, match="holds NaN or inf; nothing is written"):
        write_table(tmp_path / "ff.csv", np.arange(3.0), np.array([[0.0], [np.nan], [1.0]]), ["j"])
    assert not (tmp_path / "ff.csv").exists()


# -- 5. the Python API -------------------------------------------------------------------------
def test_the_robot_by_keyword_and_numpy_numbers():
    from replearn.runs.api import config_of

    kw = dict(controller="pd", duration=0.2)
    by_keyword = replearn.run(robot="two_link_ch8", trials=1, **kw)
    assert by_keyword.config == replearn.run("two_link_ch8", trials=1, **kw).config
    with pytest.raises(ReplearnError, match="the robot is given twice"):
        replearn.run("two_link_ch4", robot="two_link_ch8", **kw)
    h = replearn.run(trials=np.int64(2), dt=np.float32(0.002), **kw)
    assert h.config.trials == 2 and type(h.config.trials) is int
    assert h.config.dt == 0.002, "a float32 is read as its shortest decimal"
    gains = {"kp": np.array([400.0, 200.0]), "bandwidth": np.float64(12)}
    config = config_of(controller="pd", gains=gains, noise=np.bool_(True))
    assert config.noise is True and config.gains == {"kp": [400.0, 200.0], "bandwidth": 12.0}
    with pytest.raises(ReplearnError, match="no argument trails. Did you mean 'trials'?"):
        replearn.run(trails=3, **kw)
