"""A sweep's files travel with its tasks: workers that cannot read the client's files give
the rows a sweep with the files in place gives, and the rows carry each file's sha256."""

import hashlib
import json
import logging
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dask.distributed")
pytest.importorskip("pyarrow.parquet")

from replearn.errors import ReplearnError  # noqa: E402
from replearn.runs.api import execute  # noqa: E402
from replearn.runs.config import RunConfig  # noqa: E402
from replearn.sweep import files as shipping  # noqa: E402
from replearn.sweep import run_one, run_sweep  # noqa: E402

ROBOTS = Path(__file__).resolve().parents[1] / "robots"


def own_robot(folder: Path, name: str = "my_arm", scale: float = 1.0) -> Path:
    """A URDF of one's own: two_link_ch4's links (masses times ``scale``), its visuals meshes
    that exist nowhere (package:// and relative), under a name no replearn robot has."""
    text = (ROBOTS / "two_link_ch4.urdf").read_text().replace("two_link_ch4", name)
    meshes = iter(range(100))

    def mesh(_: re.Match) -> str:
        i = next(meshes)
        where = f"package://{name}/meshes/part{i}.stl" if i % 2 else f"meshes/part{i}.dae"
        return f'<visual><geometry><mesh filename="{where}"/></geometry></visual>'

    text = re.sub(r"<visual>.*?</visual>", mesh, text, flags=re.S)
    text = re.sub(
        r'<mass value="([0-9.]+)"/>', lambda m: f'<mass value="{float(m[1]) * scale}"/>', text
    )
    path = folder / f"{name}.urdf"
    path.write_text(text)
    return path


def wave(folder: Path) -> Path:
    """A motion file: 0.4 s of samples of joint1 and joint2 (t, then a column per joint)."""
    t = np.arange(0.0, 0.4001, 0.01)
    q1, q2 = 0.3 * np.sin(2 * np.pi * t), 0.2 * (1 - np.cos(2 * np.pi * t))
    path = folder / "wave.csv"
    path.write_text(
        "t,joint1,joint2\n"
        + "".join(f"{a:.3f},{b:.6f},{c:.6f}\n" for a, b, c in zip(t, q1, q2, strict=True))
    )
    return path


@pytest.fixture(scope="module")
def cluster():
    """One in-process worker (fast to start): it shares the client's process, not its files."""
    from dask.distributed import Client, LocalCluster

    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    ) as c:
        with Client(c) as client:
            yield client


@pytest.fixture
def own_files(tmp_path):
    """The user's folder (a URDF, a model URDF, a motion, a memory) and a spec of 8 runs."""
    folder = tmp_path / "client"
    folder.mkdir()
    robot, model = own_robot(folder), own_robot(folder, "my_arm_model", 1.1)
    motion = wave(folder)
    memory = folder / "memory.npz"
    base = dict(robot=str(robot), motion=str(motion), controller="pd-feedforward", trials=2)
    execute(RunConfig(**base), save_memory=memory)
    spec = {
        "base": base,
        "grid": {
            "gains.beta": [0.4, 0.8],
            "model": [None, str(model)],
            "memory": [None, str(memory)],
        },
    }
    return folder, spec


def sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def test_rows_equal_with_the_client_files_gone_and_carry_their_hashes(
    cluster, own_files, tmp_path, monkeypatch
):
    """The must-show: the client's folder is deleted once the client has read it (before
    any task runs); the rows equal those of the sweep with the files in place, column for
    column, and each says which content it read."""
    import replearn.sweep.outcome
    import replearn.sweep.runner as runner

    folder, spec = own_files
    names = ("my_arm.urdf", "my_arm_model.urdf", "wave.csv", "memory.npz")
    hashes = {name: sha256(folder / name) for name in names}
    data = {hashes[name]: (folder / name).read_bytes() for name in names}
    in_place = run_sweep(spec, tmp_path / "in_place.parquet", client=cluster, progress=False)
    assert in_place.counts() == {"complete": 8}
    last = in_place.table().to_pylist()[-1]  # the model and the memory from files
    alone = replearn.run(RunConfig.from_dict(json.loads(last["config"])))
    assert last["rms_error"] == alone.series("rms_error"), "the figures of a run alone"

    real_pack, real_localise = runner.pack, replearn.sweep.outcome.localise
    reached = {}

    def read_then_delete(configs):
        packed = real_pack(configs)
        shutil.rmtree(folder)  # from here on, nothing can read the client's files
        return packed

    def spy(config_data, bundle, contents):
        reached.update(contents)
        return real_localise(config_data, bundle, contents)

    monkeypatch.setattr(runner, "pack", read_then_delete)
    monkeypatch.setattr(replearn.sweep.outcome, "localise", spy)
    # One run per task (run_one), where the sweep in place batched (run_group).
    gone = run_sweep(spec, tmp_path / "gone.parquet", client=cluster, progress=False, batch=1)
    assert not folder.exists()
    rows = gone.table().to_pylist()
    assert rows == in_place.table().to_pylist(), "the same rows, column for column"
    assert reached == data, "each file's bytes reached the worker"

    assert all(r["status"] == "complete" for r in rows)
    for row in rows:
        assert row["robot"] == str(folder / "my_arm.urdf"), "the client's path, as given"
        assert row["robot_sha256"] == hashes["my_arm.urdf"]
        assert row["motion_sha256"] == hashes["wave.csv"]
        assert row["model_sha256"] == (hashes["my_arm_model.urdf"] if row["model"] else None)
        assert row["memory_sha256"] == (hashes["memory.npz"] if row["memory"] else None)
    # the files change the runs: the memory starts the learning further on, the model differs
    by = {(r["gains.beta"], r["model"] is None, r["memory"] is None): r["rms_error"] for r in rows}
    assert by[0.4, True, True] != by[0.4, True, False] != by[0.4, False, False]


def test_an_error_names_the_file_as_the_client_does(tmp_path):
    """A run that fails on a shipped file: the same outcome as with the file in place, its
    text naming the client's path, not the worker's copy."""
    folder = tmp_path / "client"
    folder.mkdir()
    robot = own_robot(folder)
    robot.write_text(robot.read_text().replace('<mass value="2.0"/>', '<mass value="-2.0"/>'))
    data = RunConfig(robot=str(robot), controller="pd-feedforward", trials=1).to_dict()
    here = run_one(data)
    assert here["status"] == "error" and str(robot) in here["error"]
    packed = shipping.pack([RunConfig.from_dict(data)])
    shutil.rmtree(folder)
    there = run_one(data, packed.bundles[0], packed.contents)
    assert there == here
    assert run_one(data)["error"] != here["error"], "without its bytes the file is missing"


def test_only_files_travel_and_their_bytes_are_checked(tmp_path):
    motion = wave(tmp_path)
    config = RunConfig(robot="two_link_ch4", motion=str(motion), controller="pd-feedforward")
    packed = shipping.pack([config, config])
    (bundle, again) = packed.bundles
    assert bundle == again and list(packed.contents) == [sha256(motion)], "read once"
    assert bundle.hashes() == {
        "robot_sha256": None,  # a robot's name: every worker has replearn's robots
        "model_sha256": None,
        "motion_sha256": sha256(motion),
        "memory_sha256": None,
    }
    local = shipping.localise(config.to_dict(), bundle, packed.contents)
    copy = Path(local.config_data["motion"])
    assert copy.name == "wave.csv" and copy.parent.name == sha256(motion)
    assert copy.read_bytes() == motion.read_bytes() and copy != motion
    bad = shipping.FileBundle((shipping.ShippedFile("motion", str(motion), "0" * 64),))
    with pytest.raises(ReplearnError, match="changed"):
        shipping.localise(config.to_dict(), bad, {"0" * 64: b"t,joint1\n"})
    with pytest.raises(ReplearnError, match="did not reach"):
        shipping.localise(config.to_dict(), bundle, {})


def test_a_folder_whose_rows_read_another_content_is_refused(cluster, tmp_path):
    robot, motion = own_robot(tmp_path), wave(tmp_path)
    spec = {
        "base": {"robot": str(robot), "motion": str(motion), "trials": 1},
        "grid": {"controller": ["pd", "pd-feedforward"]},
    }
    out = tmp_path / "o.parquet"
    first = run_sweep(spec, out, client=cluster, progress=False, batch=1)
    assert first.ran == 2
    assert run_sweep(spec, out, client=cluster, progress=False).skipped == 2, "same files"
    motion.write_text(motion.read_text().replace("0.3", "0.31", 1) + "\n")
    with pytest.raises(ReplearnError, match="motion file .*wave.csv as it was"):
        run_sweep(spec, out, client=cluster, progress=False)
