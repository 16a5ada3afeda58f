"""Joint logs from CSV files and ROS 2 bags (replearn.runs.logs), read by learn and identify."""

import builtins

import numpy as np
import pytest

import replearn
from replearn.cli import main
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.runs.logs import read_log

rosbags = pytest.importorskip("rosbags")


def write_bag(path, t, names, q, dq, u, storage="sqlite3", topic="/joint_states", extra=(),
              fingers=()):  # fmt: skip
    """A ROS 2 bag of sensor_msgs/JointState at times ``t`` (s), written with rosbags.

    ``dq`` None: messages without velocities; ``extra``: joints in messages of their own,
    ``fingers``: joints in the same messages (zeros).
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
            more = np.zeros(len(fingers))
            msg = JointState(
                Header(Time(ns // 10**9, ns % 10**9), "base"),
                [names[j] for j in order] + list(fingers),
                np.r_[q[k, order], more].astype(float),
                np.zeros(0) if dq is None else np.r_[dq[k, order], more].astype(float),
                np.r_[u[k, order], more].astype(float),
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
    with pytest.warns(ReplearnWarning, match="joint.s. finger are ignored"):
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


def _states_at(plant, trial, times):
    """The plant's true (q, q') at ``times`` (s), integrated from the nearest trial sample.

    From sample k at t_k + d: forward with u_k for d >= 0, backward with u_{k-1} (the command
    in force before t_k) for d < 0.
    """
    from scipy.integrate import solve_ivp

    dt, n, N = trial.desired.dt, trial.q.shape[1], trial.u.shape[0]
    q, v = np.empty((times.size, n)), np.empty((times.size, n))
    for j, tj in enumerate(times):
        k = int(round(tj / dt))
        d = tj - k * dt
        u = trial.u[min(k, N - 1) if d >= 0 else max(k - 1, 0)]
        x0 = np.concatenate([trial.q[k], trial.v[k]])
        sol = solve_ivp(lambda _, x, u=u: plant.derivative(x, u), (0.0, d), x0, rtol=1e-12,
                        atol=1e-14, method="DOP853")  # fmt: skip
        q[j], v[j] = sol.y[:n, -1], sol.y[n:, -1]
    return q, v


def test_a_log_with_jitter_an_offset_and_another_joint_learns_as_the_clean_log(tmp_path, capsys):
    """Stamps +-2 % dt off the grid, from t = 1234.5 s, a gripper's columns: the same next ff.

    The resampled log is the clean one moved in time by the first sample's jitter d_0 (its
    time is made 0): the PD's error moves by up to max|q'| |d_0| and its rate by max|q''|
    |d_0|, so the next feedforward H + beta Q(T) moves by up to beta (kp max|q'| + kd
    max|q''|) |d_0|, with 1.5 for the Q-filter's overshoot.
    """
    from replearn.runs.api import build

    h = replearn.run("two_link_ch4", controller="pd-feedforward", trials=1, duration=0.3)
    cfg = tmp_path / "run.json"
    cfg.write_text(h.config.to_json())
    names, trial = h.true_robot.joint_names, h.trials[0]
    dt, n = trial.desired.dt, len(names)
    u = np.vstack([trial.u, trial.u[-1:]])
    _csv(tmp_path / "clean.csv", trial.t, names, trial.q, trial.v, u)
    jitter = np.random.default_rng(7).uniform(-0.02, 0.02, trial.t.size) * dt
    jitter[-1] = abs(jitter[-1])  # the log reaches the motion's end
    built = build(h.config)
    q, v = _states_at(built.plant, trial, trial.t + jitter)
    extra = np.random.default_rng(8).normal(size=(trial.t.size, 3))  # a gripper's q, dq, u
    rows = np.column_stack([1234.5 + trial.t + jitter, q, v, u, extra])
    head = ",".join(["t"] + [f"{p}_{j}" for p in ("q", "dq", "u") for j in names]
                    + ["q_gripper", "dq_gripper", "u_gripper"])  # fmt: skip
    np.savetxt(tmp_path / "jit.csv", rows, delimiter=",", header=head, comments="", fmt="%.17g")
    common = ["learn", "--config", str(cfg), "--trial"]
    assert main([*common, str(tmp_path / "clean.csv"), "--out", str(tmp_path / "c.csv")]) == 0
    assert "resampled" not in capsys.readouterr().err
    assert main([*common, str(tmp_path / "jit.csv"), "--out", str(tmp_path / "j.csv")]) == 0
    err = capsys.readouterr().err
    assert "joint(s) gripper are ignored" in err and "resampled onto the motion's" in err
    clean = np.loadtxt(tmp_path / "c.csv", delimiter=",", skiprows=1)[:, 1:]
    jit = np.loadtxt(tmp_path / "j.csv", delimiter=",", skiprows=1)[:, 1:]
    law = built.law
    from replearn.controllers.base import Task

    law.reset(Task(built.reference, built.nominal, built.plant.spec))
    acc = np.gradient(trial.v, dt, axis=0)
    kp, kd = np.max(np.abs(law.kp)), np.max(np.abs(law.kd))
    move = kp * np.max(np.abs(trial.v)) + kd * np.max(np.abs(acc))  # N m per s of shift
    bound = 1.5 * law.beta * abs(jitter[0]) * move
    diff = float(np.max(np.abs(jit - clean)))
    learnt = float(np.max(np.abs(clean)))
    assert n == 2 and learnt > 0.1 and diff <= bound, (diff, bound, learnt)


def test_a_bag_with_stamp_jitter_and_finger_joints_is_learnt_from(tmp_path, capsys):
    """A bag as a Panda's: 1 kHz stamps +-20 us, the fingers in each message; as its CSV."""
    h = replearn.run("two_link_ch4", controller="pd-feedforward", trials=1, duration=0.3)
    cfg = tmp_path / "run.json"
    cfg.write_text(h.config.to_json())
    names, trial = h.true_robot.joint_names, h.trials[0]
    u = np.vstack([trial.u, trial.u[-1:]])
    rng = np.random.default_rng(3)
    t = trial.t + rng.integers(-20000, 20000, trial.t.size) * 1e-9
    t[-1] = trial.t[-1]  # the log reaches the motion's end
    fingers = ("finger_joint1", "finger_joint2")
    write_bag(tmp_path / "bag", t, names, trial.q, trial.v, u, fingers=fingers)
    _csv(tmp_path / "log.csv", t, names, trial.q, trial.v, u)
    common = ["learn", "--config", str(cfg), "--trial"]
    assert main([*common, str(tmp_path / "bag"), "--out", str(tmp_path / "bag.csv")]) == 0
    err = capsys.readouterr().err
    assert "finger_joint1, finger_joint2 are ignored" in err and "resampled" in err
    assert main([*common, str(tmp_path / "log.csv"), "--out", str(tmp_path / "csv.csv")]) == 0
    from_bag = np.loadtxt(tmp_path / "bag.csv", delimiter=",", skiprows=1)
    from_csv = np.loadtxt(tmp_path / "csv.csv", delimiter=",", skiprows=1)
    assert np.max(np.abs(from_bag)) > 0.1
    # the bag's stamps are whole ns: its times are the CSV's to 1 ns
    assert np.max(np.abs(from_bag - from_csv)) <= 1e-6


@pytest.mark.parametrize(
    ("cut", "said"),
    [
        ("gap", "no sample between t = 0.1 and 0.106 s"),
        ("end", "the log ends at t = 0.29 s (from its first sample), before the motion's end"),
    ],
)
def test_a_log_with_a_gap_or_short_of_the_end_is_refused(tmp_path, capsys, cut, said):
    h = replearn.run("two_link_ch4", controller="pd-feedforward", trials=1, duration=0.3)
    cfg = tmp_path / "run.json"
    cfg.write_text(h.config.to_json())
    names, trial = h.true_robot.joint_names, h.trials[0]
    u = np.vstack([trial.u, trial.u[-1:]])
    keep = np.ones(trial.t.size, bool)
    if cut == "gap":
        keep[101:106] = False  # 6 dt between two samples: more than 5 dt
    else:
        keep[-10:] = False
    _csv(tmp_path / "log.csv", trial.t[keep], names, trial.q[keep], trial.v[keep], u[keep])
    capsys.readouterr()
    assert main(["learn", "--config", str(cfg), "--trial", str(tmp_path / "log.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0], err


def test_the_feedforward_times_are_the_shortest_that_read_back(tmp_path):
    from replearn.controllers.memory import write_table

    t = np.arange(400) * 1e-3
    table = np.random.default_rng(0).normal(size=(400, 2))
    write_table(tmp_path / "ff.csv", t, table, ["a", "b"])
    lines = (tmp_path / "ff.csv").read_text().splitlines()
    times = [line.split(",")[0] for line in lines[1:]]
    shortest = [repr(float(v)) for v in t]
    assert times[3] == "0.003"
    assert all(len(a) <= len(b) for a, b in zip(times, shortest, strict=True))
    back = np.loadtxt(tmp_path / "ff.csv", delimiter=",", skiprows=1)
    assert back[:, 0].tobytes() == t.tobytes() and back[:, 1:].tobytes() == table.tobytes()
