import numpy as np
import pytest

import replearn
from replearn.errors import ReplearnError
from replearn.model.loading import load_robot
from replearn.motion.files import read_motion
from replearn.motion.trajectory import rest_to_rest, sinusoid


@pytest.fixture(scope="module")
def ur5():
    return load_robot("ur5")


def pick_and_place(robot, t):
    """Home -> over the part -> down -> up -> over the bin, rest to rest, (len(t), 6)."""
    home = robot.reference
    pick = home + np.array([0.6, -0.3, 0.4, -0.2, 0.3, 0.0])
    place = home + np.array([-0.7, -0.2, 0.3, 0.1, -0.3, 0.5])
    T = t[-1] / 2
    s1, s2 = rest_to_rest(t, T), rest_to_rest(t - T, T)
    return home + np.outer(s1, pick - home) + np.outer(s2, place - pick)


def write_csv(path, t, q, names):
    header = ",".join(["t", *names])
    np.savetxt(path, np.column_stack([t, q]), delimiter=",", header=header, comments="")


def test_csv_pick_and_place_on_the_ur5_runs(tmp_path, ur5):
    t = np.arange(301) * 0.01  # 100 Hz samples, 3 s
    path = tmp_path / "pick.csv"
    write_csv(path, t, pick_and_place(ur5, t), ur5.joint_names)
    h = replearn.run("ur5", motion=str(path), controller="pd-feedforward", trials=2)
    assert h.resolved.trajectory == "pick" and h.duration == pytest.approx(3.0)
    assert "quintic spline" in h.resolved.motion_notes
    assert h.metrics()[1]["rms_error"] < h.metrics()[0]["rms_error"]


def test_spline_derivatives_and_their_stated_error(tmp_path, ur5):
    """A known analytic motion sampled at 100 Hz: v and a from the quintic spline."""
    exact = sinusoid(ur5.reference, [0.3] * 6, [0.5] * 6, duration=2.0, dt=1e-3)
    t = exact.t[::10]
    path = tmp_path / "sin.csv"
    write_csv(path, t, exact.q[::10], ur5.joint_names)
    traj, notes = read_motion(path, ur5, 1e-3)
    inner = slice(100, -100)  # the spline's ends are free: compare away from them
    err_v = np.sqrt(np.mean((traj.v - exact.v)[inner] ** 2))
    err_a = np.sqrt(np.mean((traj.a - exact.a)[inner] ** 2))
    assert notes.fit_rms < 1e-12
    assert err_v < 1e-5 and err_a < 1e-3
    # the stated estimates are within a factor 10 of the true RMS error over the motion
    true_v = np.sqrt(np.mean((traj.v - exact.v) ** 2))
    assert true_v / 10 < notes.velocity_error < true_v * 10


@pytest.mark.parametrize("suffix", ["csv", "toml"])
def test_waypoints_are_timed_within_the_limits(tmp_path, ur5, suffix):
    home = ur5.reference
    points = np.array([home, home + 0.5, home - 0.3, home])
    path = tmp_path / f"way.{suffix}"
    if suffix == "csv":
        np.savetxt(path, points, delimiter=",", header=",".join(ur5.joint_names), comments="")
    else:
        rows = ", ".join("[" + ", ".join(repr(float(x)) for x in p) + "]" for p in points)
        names = ", ".join(f'"{n}"' for n in ur5.joint_names)
        path.write_text(f"joints = [{names}]\nwaypoints = [{rows}]\n")
    traj, notes = read_motion(path, ur5, 1e-3)
    assert notes.kind == "waypoints"
    assert np.all(np.abs(traj.v) <= 0.5 * ur5.limits.velocity + 1e-9)
    np.testing.assert_allclose(traj.q[0], home) and np.testing.assert_allclose(traj.q[-1], home)
    h = replearn.run("ur5", motion=str(path), controller="pd-feedforward", trials=1)
    assert h.metrics()[0]["rms_error"] < 0.1


def test_a_motion_too_fast_is_refused_with_joint_and_time(tmp_path, ur5):
    t = np.arange(201) * 0.01
    q = np.tile(ur5.reference, (t.size, 1))
    q[:, 2] += 3.0 * rest_to_rest(t, 1.0)  # elbow: 3 rad in 1 s, peak 5.6 rad/s > 3.15
    path = tmp_path / "fast.csv"
    write_csv(path, t, q, ur5.joint_names)
    with pytest.raises(ReplearnError, match=r"velocity limit of joint 'elbow_joint' at t = 0\.5"):
        replearn.run("ur5", motion=str(path), controller="pd-feedforward", trials=1)


def test_missing_joint_column_is_named(tmp_path, ur5):
    path = tmp_path / "bad.csv"
    write_csv(path, np.arange(10) * 0.1, np.zeros((10, 5)), ur5.joint_names[:5])
    with pytest.raises(ReplearnError, match="missing: wrist_3_joint"):
        read_motion(path, ur5, 1e-3)


def test_a_python_trajectory_runs_and_is_recorded_by_name():
    tr = sinusoid([0, 0], [0.3, 0.2], [0.5, 0.5], duration=1.0, dt=1e-3, name="mine")
    h = replearn.run("two_link_ch4", controller="pd-feedforward", trials=2, trajectory=tr)
    assert h.config.trajectory == "python:mine"
    assert "not rerunnable" in h.resolved.motion_notes
    with pytest.raises(ReplearnError, match="cannot be rerun from the JSON alone"):
        replearn.run(h.config)
    # another dt: resampled to it
    h2 = replearn.run("two_link_ch4", controller="pd", trials=1, trajectory=tr, dt=2e-3)
    assert h2.dt == pytest.approx(2e-3)
