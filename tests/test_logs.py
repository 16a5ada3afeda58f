"""Joint logs from CSV files and ROS 2 bags (replearn.runs.logs), read by learn and identify."""

import builtins

import numpy as np
import pytest

import replearn
from replearn.cli import main
from replearn.errors import ReplearnError
from replearn.runs.logs import read_log

rosbags = pytest.importorskip("rosbags")


def write_bag(path, t, names, q, dq, u, storage="sqlite3", topic="/joint_states", extra=()):
    """A ROS 2 bag of sensor_msgs/JointState at times ``t`` (s), written with rosbags.

    ``dq`` None: messages without velocities.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    start = 1_700_000_000 * 10**9  # a wall-clock start, as a robot's bag has
    with Writer(path, version=8, storage_plugin=plugin) as writer:
        conn = writer.add_connection(topic, JointState.__msgtype__, typestore=store)
        for k, tk in enumerate(t):
            ns = start + round(tk * 1e9)
            for other in extra:  # a gripper's own messages on the same topic
                msg = JointState(Header(Time(ns // 10**9, ns % 10**9), ""), [other],
                                 np.zeros(1), np.zeros(1), np.zeros(1))  # fmt: skip
                writer.write(conn, ns, store.serialize_cdr(msg, JointState.__msgtype__))
            order = list(reversed(range(len(names))))  # by name, not by position
            msg = JointState(
                Header(Time(ns // 10**9, ns % 10**9), "base"),
                [names[j] for j in order],
                q[k, order].astype(float),
                np.zeros(0) if dq is None else dq[k, order].astype(float),
                u[k, order].astype(float),
            )
            writer.write(conn, ns + 1000, store.serialize_cdr(msg, JointState.__msgtype__))


def _csv(path, t, names, q, dq, u):
    rows = np.column_stack([t, q, dq, u])
    head = ",".join(["t"] + [f"{p}_{n}" for p in ("q", "dq", "u") for n in names])
    np.savetxt(path, rows, delimiter=",", header=head, comments="", fmt="%.17g")


def test_a_bag_reads_as_its_csv(tmp_path):
    names = ["a", "b"]
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 50))
    q, dq, u = rng.normal(size=(3, 50, 2))
    _csv(tmp_path / "log.csv", t, names, q, dq, u)
    write_bag(tmp_path / "bag", t, names, q, dq, u, extra=("finger",))
    csv_log = read_log(tmp_path / "log.csv", names)
    bag_log = read_log(tmp_path / "bag", names)
    assert np.max(np.abs(bag_log.t - (t - t[0]))) < 1e-9
    for key in ("q", "dq", "u"):
        assert np.array_equal(getattr(bag_log, key), getattr(csv_log, key))
    with pytest.raises(ReplearnError, match="no topic '/other'.*/joint_states"):
        read_log(tmp_path / "bag", names, topic="/other")
    with pytest.raises(ReplearnError, match="lacks joint.*c"):
        read_log(tmp_path / "bag", ["a", "b", "c"])


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_learn_from_a_bag_gives_the_next_feedforward_of_its_csv(tmp_path, storage):
    """A simulated trial written to a ROS 2 bag learns to the same feedforward as its CSV."""
    h = replearn.run("two_link_ch4", controller="pd-feedforward", trials=1, duration=0.3)
    cfg = tmp_path / "run.json"
    cfg.write_text(h.config.with_changes(trials=1).to_json())
    names = h.true_robot.joint_names
    trial = h.trials[0]
    u = np.vstack([trial.u, np.zeros((1, len(names)))])
    _csv(tmp_path / "log.csv", trial.t, names, trial.q, trial.v, u)
    write_bag(tmp_path / "bag", trial.t, names, trial.q, trial.v, u, storage=storage)
    common = ["learn", "--config", str(cfg), "--trial"]
    assert main([*common, str(tmp_path / "log.csv"), "--out", str(tmp_path / "csv.csv")]) == 0
    assert main([*common, str(tmp_path / "bag"), "--out", str(tmp_path / "bag.csv")]) == 0
    from_csv = np.loadtxt(tmp_path / "csv.csv", delimiter=",", skiprows=1)
    from_bag = np.loadtxt(tmp_path / "bag.csv", delimiter=",", skiprows=1)
    assert np.max(np.abs(from_csv)) > 0.1  # something was learnt
    assert np.max(np.abs(from_bag - from_csv)) <= 1e-9


def test_without_rosbags_one_line_names_the_extra(tmp_path, monkeypatch, capsys):
    names = ["joint1", "joint2"]
    t = np.arange(3) * 1e-3
    write_bag(tmp_path / "bag", t, names, *np.zeros((3, 3, 2)))
    real_import = builtins.__import__

    def no_rosbags(name, *args, **kw):
        if name.startswith("rosbags"):
            raise ImportError(name)
        return real_import(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_rosbags)
    cfg = tmp_path / "run.toml"
    cfg.write_text('robot = "two_link_ch4"\ncontroller = "pd-feedforward"\nduration = 0.2\n')
    assert main(["learn", "--config", str(cfg), "--trial", str(tmp_path / "bag")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'replearn[ros]'" in err[0]
