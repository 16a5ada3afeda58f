"""replearn identify: inertial parameters and joint friction fitted to a robot's log."""

import json

import numpy as np
import pinocchio as pin
import pytest

from replearn import load_robot
from replearn.analysis.identification import (
    constrained_minimum,
    identify_log,
    linear_model,
    pseudo_inertia,
    smooth,
)
from replearn.cli import main
from replearn.errors import ReplearnError
from replearn.model.urdf_edit import locked_parts

#: the perturbed robot's joint friction: viscous (N m s/rad) and Coulomb (N m).
DAMPING = np.array([0.2, 0.2, 0.15, 0.15, 0.1, 0.1, 0.05])
COULOMB = np.array([0.4, 0.4, 0.3, 0.3, 0.2, 0.2, 0.1])
#: noise (standard deviation) on q (rad), q' (rad/s) and the torque (N m).
NOISE = (1e-4, 1e-2, 0.2)


def excitation(robot, duration=20.0, harmonics=6, seed=0):
    """A Fourier series per joint (one period over ``duration``) within the joint limits.

    q_j(t) = q0_j + sum_l a_lj sin(l w t) / (l w) - b_lj cos(l w t) / (l w), scaled to 80 %
    of each joint's half range about its middle (at most 1.5 rad) and 60 % of its speed
    limit (at most 2 rad/s).
    Returns a function t -> (q, q', q'').
    """
    rng = np.random.default_rng(seed)
    w = 2 * np.pi / duration
    lw = w * np.arange(1, harmonics + 1)
    a, b = rng.normal(size=(2, harmonics, robot.dof))

    def series(t, d):
        phase = np.outer(t, lw)[:, :, None] + d * np.pi / 2  # d-th derivative: shift by d pi/2
        gain = (lw ** (d - 1))[None, :, None]
        return np.sum(gain * (a * np.sin(phase) - b * np.cos(phase)), axis=1)

    grid = np.linspace(0, duration, 4001)
    base = series(grid, 0)
    offset = base.mean(axis=0)
    lo, hi = robot.limits.lower, robot.limits.upper
    reach = np.minimum(0.8 * 0.5 * (hi - lo), 1.5)  # rad about the middle
    speed = np.minimum(0.6 * robot.limits.velocity, 2.0)  # rad/s
    k = reach / np.max(np.abs(base - offset), axis=0)
    k = k * np.minimum(1.0, speed / (k * np.abs(series(grid, 1)).max(0)))
    middle = 0.5 * (lo + hi)
    return lambda t: (middle + k * (series(t, 0) - offset), k * series(t, 1), k * series(t, 2))


def simulated_log(true, damping, coulomb, duration=20.0, noise=NOISE, seed=0, vs=1e-3):
    """Times (irregular, 0.7 to 1.3 ms apart), q, q', torque of ``true`` on the excitation.

    The torque is the inverse dynamics plus D q' + F_c tanh(q'/v_s); noise on all three.
    """
    rng = np.random.default_rng(seed + 1)
    t = np.cumsum(rng.uniform(0.7e-3, 1.3e-3, int(duration / 1e-3)))
    t = t[t < duration]
    q, v, a = excitation(true, duration, seed=seed)(t)
    u = np.array([true.inverse_dynamics(q[i], v[i], a[i]) for i in range(t.size)])
    u += damping * v + coulomb * np.tanh(v / vs)
    return (t, q + noise[0] * rng.normal(size=q.shape), v + noise[1] * rng.normal(size=v.shape),
            u + noise[2] * rng.normal(size=u.shape))  # fmt: skip


def write_csv(path, names, t, q, v, u):
    head = ",".join(["t"] + [f"{p}_{n}" for p in ("q", "dq", "u") for n in names])
    np.savetxt(path, np.column_stack([t, q, v, u]), delimiter=",", header=head, comments="",
               fmt="%.17g")  # fmt: skip


def true_heldout_rms(true, damping, coulomb, t, q, v, u, found):
    """Per joint torque RMS of the true model on the held-out tail, through the same smoothing."""
    s = smooth(t, q, v, u, found.cutoff, found.stiction_speed)
    A, b = linear_model(true, s.part(s.t >= found.split))
    p = np.concatenate([true.parameters, true.model.armature, damping, coulomb])
    return np.sqrt(np.mean((A @ p - b).reshape(-1, true.dof) ** 2, axis=0))


def test_the_pseudo_inertia_is_positive_exactly_for_physical_bodies():
    rng = np.random.default_rng(3)
    for _ in range(5):
        box = pin.Inertia.FromBox(rng.uniform(0.1, 5), *rng.uniform(0.01, 0.5, 3))
        body = pin.SE3.Random().act(box)
        J = pseudo_inertia(body.toDynamicParameters())
        assert np.allclose(J, pin.PseudoInertia.FromInertia(body).toMatrix(), atol=1e-12)
        assert np.linalg.eigvalsh(J)[0] > 0
    # principal moments 1, 1, 3 break the triangle inequality: J has a negative eigenvalue
    bad = pin.Inertia(1.0, rng.normal(size=3), np.diag([1.0, 1.0, 3.0]))
    assert np.linalg.eigvalsh(pseudo_inertia(bad.toDynamicParameters()))[0] < 0


def test_the_constrained_minimum_is_physical_and_beats_the_projection():
    """A fit whose unconstrained minimum is no body: the constrained one is on the boundary."""
    rng = np.random.default_rng(0)
    target = pin.Inertia(1.0, np.zeros(3), np.diag([1.0, 1.0, 3.0])).toDynamicParameters()
    M = rng.normal(size=(30, 10))
    H = M.T @ M
    start = pin.Inertia(1.0, np.zeros(3), np.diag([1.0, 1.0, 1.0])).toDynamicParameters()
    p = constrained_minimum(H, target, start, 1, np.zeros(10))
    eig = np.linalg.eigvalsh(pseudo_inertia(p))
    assert eig[0] >= 0 and eig[0] < 1e-6 * eig[-1]  # on the boundary, inside
    cost = lambda x: (x - target) @ H @ (x - target)  # noqa: E731
    # no physical body on the segment from start to target does better
    segment = [start + a * (target - start) for a in np.linspace(0, 1, 201)]
    physical = [x for x in segment if np.linalg.eigvalsh(pseudo_inertia(x))[0] >= 0]
    assert cost(p) <= min(cost(x) for x in physical) + 1e-9


def test_smoothing_halves_the_cutoff_on_an_irregular_grid():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 20000))
    # gain 1 / (1 + (f / f_c)^4); in the stop band the irregular grid leaks a little more
    cases = ((1.0, 1 / (1 + (1 / 5) ** 4), 0.03), (5.0, 0.5, 0.03), (10.0, 1 / 17, 0.15))
    for f, gain, rel in cases:
        y = np.sin(2 * np.pi * f * t)[:, None]
        s = smooth(t, y, None, y, cutoff=5.0)
        inner = (s.t > 2) & (s.t < t[-1] - 2)
        measured = np.sqrt(2 * np.mean(s.u[inner, 0] ** 2))
        assert measured == pytest.approx(gain, rel=rel), f
        # q'' is the derivative of the smoothed q' (here: of the derivative of q's spline)
        expected = -gain * (2 * np.pi * f) ** 2 * np.sin(2 * np.pi * f * s.t[inner])
        assert np.max(np.abs(s.a[inner, 0] - expected)) < 0.05 * (2 * np.pi * f) ** 2


def test_bad_settings_are_refused():
    arm = load_robot("two_link_ch4")
    t = np.arange(0, 2, 1e-3)
    z = np.zeros((t.size, 2))
    with pytest.raises(ReplearnError, match="sampling rate .1000 Hz.; give a lower --cutoff"):
        identify_log(arm, t, z, z, z, cutoff=400.0)
    for bad in (0.0, -5.0, float("nan")):  # not "lower": the fix is a positive cutoff
        with pytest.raises(ReplearnError, match="give a --cutoff above 0"):
            identify_log(arm, t, z, z, z, cutoff=bad)
    with pytest.raises(ReplearnError, match="it needs at least"):
        identify_log(arm, t, z, z, z, cutoff=1.0)
    with pytest.raises(ReplearnError, match="--holdout"):
        identify_log(arm, t, z, z, z, holdout=0.95)


def test_identify_a_two_link_arm_from_a_bag(tmp_path, capsys):
    """The command on a ROS 2 bag without velocities; the URDF it writes loads and is better.

    Also: an output that would overwrite an input, and a log with a NaN, are refused.
    """
    pytest.importorskip("rosbags")
    from test_logs import write_bag

    arm = load_robot("two_link_ch8")
    true = arm.with_bodies_scaled([1.3, 0.8]).with_payload(0.3)
    D, F = np.array([0.3, 0.2]), np.array([0.5, 0.3])
    t, q, v, u = simulated_log(true, D, F, duration=8.0, noise=(1e-4, 1e-2, 0.05))
    write_bag(tmp_path / "bag", t, arm.joint_names, q, None, u)  # no velocities: from q
    out = tmp_path / "arm_id.urdf"
    robot = str(arm.source)
    assert main(["identify", robot, "--log", str(tmp_path / "bag"), "--out", str(out)]) == 0
    report = capsys.readouterr().out
    assert "held-out" in report
    side = json.loads(out.with_suffix(".json").read_text())
    loaded = load_robot(out)
    for j, name in enumerate(arm.joint_names):
        row = side["joints"][name]
        assert row["heldout_rms_identified"] < 0.2 * row["heldout_rms_urdf"]
        assert loaded.model.damping[j] == pytest.approx(row["damping"])
        assert row["damping"] == pytest.approx(D[j], rel=0.2)
        assert row["friction"] == pytest.approx(F[j], rel=0.2)
    assert main(["identify", robot, "--log", str(out), "--out", str(out)]) == 2
    assert "overwrite an input" in capsys.readouterr().err
    u[5, 1] = np.nan
    write_csv(tmp_path / "nan.csv", arm.joint_names, t, q, v, u)
    assert main(["identify", robot, "--log", str(tmp_path / "nan.csv"), "--out", str(out)]) == 2
    assert "u_joint2" in capsys.readouterr().err


@pytest.mark.slow
def test_a_perturbed_panda_is_identified_to_within_1_1_of_the_truth(tmp_path):
    """20 s of a Fourier excitation of a perturbed Panda with friction and noisy q, q', u.

    The identified model's torque RMS on the held-out tail is within 1.1x of the true
    model's at every joint (other seeds: docs/readings.md); the URDF's is far off; the URDF
    written loads as a robot and as a --model; body 1's mass (which a vertical first axis
    never excites) stays the URDF's.
    """
    panda = load_robot("panda")
    true = panda.nominal(0.2).with_payload(0.5)
    t, q, v, u = simulated_log(true, DAMPING, COULOMB)
    log = tmp_path / "log.csv"
    write_csv(log, panda.joint_names, t, q, v, u)
    out = tmp_path / "panda_id.urdf"
    assert main(["identify", "panda", "--log", str(log), "--out", str(out)]) == 0
    found = identify_log(panda, t, q, v, u, fixed=locked_parts(panda.source, panda))
    truth = true_heldout_rms(true, DAMPING, COULOMB, t, q, v, u, found)
    ratio = found.heldout_rms / truth
    print("held-out RMS identified", found.heldout_rms.round(4), "true", truth.round(4),
          "URDF", found.prior_heldout_rms.round(4), "ratio", ratio.round(3))  # fmt: skip
    assert np.all(ratio <= 1.1)
    assert np.sqrt(np.mean(found.heldout_rms**2) / np.mean(truth**2)) <= 1.1
    assert np.all(found.prior_heldout_rms > 3 * truth)
    side = json.loads(out.with_suffix(".json").read_text())
    for j, name in enumerate(panda.joint_names):
        assert side["joints"][name]["heldout_rms_identified"] == pytest.approx(
            found.heldout_rms[j], rel=1e-9
        )
    assert "panda_joint1.m" in side["not_excited"]
    print("excited Izz and armature:", [n for n in side["excited"] if "Izz" in n or "arm" in n])
    print("armature", found.armature, "not excited but moved", side["not_excited_but_moved"])
    # joint 1's armature and body 1's Izz are one column: their sum is what the log sets
    assert "panda_joint3.Izz" in side["excited"]
    assert np.all(found.armature >= 0.0)
    loaded = load_robot(out)
    assert loaded.model.inertias[1].mass == pytest.approx(panda.model.inertias[1].mass, rel=1e-3)
    assert np.allclose(loaded.parameters, found.robot.parameters, rtol=1e-9, atol=1e-12)
    assert main(["run", "panda", "--model", str(out), "--trials", "1", "--duration", "0.2",
                 "--quiet"]) == 0  # fmt: skip
