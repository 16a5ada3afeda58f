"""The true robot's differences from its URDF: perturbed bodies, tools, friction, armature,
delays and encoder rounding. Each is plant side only, seeded, and does what its help says."""

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

import replearn
from replearn import ReplearnError, TrialSettings, load_robot
from replearn.controllers.base import Controller
from replearn.model.differences import (
    Tool,
    consistency_margin,
    perturbed,
    pseudo_inertia,
    with_armature,
    with_tool,
    without_subtree,
)
from replearn.model.robot import Robot
from replearn.motion.trajectory import polynomial
from replearn.plants.friction import PANDA_FRICTION, JointFrictionPlant
from replearn.plants.rigid import RigidPlant
from replearn.runs.api import build
from replearn.runs.batch import refusal
from replearn.runs.config import RunConfig
from replearn.runs.simulate import MeasurementNoise, run_trial
from replearn.scenarios.grammar import parse_friction, parse_tool


class Commands(Controller):
    """A fixed command sequence u[i] (as feedforward), whatever is measured."""

    name = ""
    summary = "test double"

    def __init__(self, u):
        self.u = np.atleast_2d(np.asarray(u, float))

    def command(self, i, y):
        u = self.u[min(i, len(self.u) - 1)]
        return np.zeros_like(u), u


@pytest.fixture(scope="module")
def two_link():
    return load_robot("two_link_ch4")


def _postures(robot, count, seed=1):
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.limits.lower), robot.limits.lower, -np.pi)
    hi = np.where(np.isfinite(robot.limits.upper), robot.limits.upper, np.pi)
    return [rng.uniform(lo, hi) for _ in range(count)]


# -- perturb ----------------------------------------------------------------------------------


def _principal_ok(body):
    """Mass >= 0 and principal moments about the centre obeying the triangle inequality."""
    if body.mass == 0:
        return True
    moments = np.sort(np.linalg.eigvalsh(body.inertia))
    scale = max(moments[-1], 1e-12)
    return moments[0] >= -1e-9 * scale and moments[2] <= moments[0] + moments[1] + 1e-9 * scale


@pytest.mark.parametrize("name", ["panda", "ur5", "kinova"])
def test_perturbed_bodies_stay_physical_for_many_seeds(name):
    robot = load_robot(name)
    strict = [consistency_margin(b) > 1e-12 for b in robot.model.inertias[1:]]
    for seed in range(40):
        out = perturbed(robot, 0.3, seed)
        for j, body in enumerate(out.model.inertias[1:]):
            margin = consistency_margin(body)
            assert margin > (0.0 if strict[j] else -1e-12), (name, seed, j, margin)
            assert _principal_ok(body), (name, seed, j)
            original = robot.model.inertias[j + 1].mass
            assert abs(body.mass - original) <= 0.3 * original + 1e-15


def test_perturbed_mass_matrix_within_the_stated_bound(panda):
    """(1 - p) M <= M' <= (1 + p) M: the generalised eigenvalues of (M', M) lie in [1-p, 1+p]."""
    p = 0.3
    spread = []
    for seed in range(5):
        out = perturbed(panda, p, seed)
        for q in _postures(panda, 10, seed):
            M, Mp = panda.mass_matrix(q), out.mass_matrix(q)
            L = np.linalg.cholesky(M)
            Li = np.linalg.inv(L)
            ratio = np.linalg.eigvalsh(Li @ Mp @ Li.T)
            assert ratio.min() >= 1 - p - 1e-9 and ratio.max() <= 1 + p + 1e-9
            spread.append(np.abs(ratio - 1).max())
    assert max(spread) > 0.1  # the robot is changed, not just kept within the bound


def test_perturbed_is_reproducible_and_seeded(panda):
    a, b, c = perturbed(panda, 0.3, 7), perturbed(panda, 0.3, 7), perturbed(panda, 0.3, 8)
    assert np.array_equal(a.parameters, b.parameters)
    assert not np.allclose(a.parameters, c.parameters)
    assert np.array_equal(perturbed(panda, 0.0, 7).parameters, panda.parameters)
    centres = [b.lever for b in a.model.inertias[1:]]
    assert not np.allclose(centres, [b.lever for b in panda.model.inertias[1:]])
    with pytest.raises(ReplearnError, match="perturb"):
        perturbed(panda, 1.0)


# -- tools ------------------------------------------------------------------------------------


def _urdf_inertia(link):
    """A URDF link's <inertial> as a pin.Inertia in the link's frame (rpy 0 in these files)."""
    inertial = link.find("inertial")
    mass = float(inertial.find("mass").get("value"))
    origin = inertial.find("origin")
    xyz = (
        np.array([float(x) for x in origin.get("xyz", "0 0 0").split()])
        if origin is not None
        else np.zeros(3)
    )
    assert origin is None or all(float(r) == 0 for r in origin.get("rpy", "0 0 0").split())
    i = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}
    inertia = np.array(
        [
            [i["ixx"], i["ixy"], i["ixz"]],
            [i["ixy"], i["iyy"], i["iyz"]],
            [i["ixz"], i["iyz"], i["izz"]],
        ]
    )
    return pin.Inertia(mass, xyz, inertia)


def test_remove_tool_gives_the_urdf_link_without_the_hand(panda):
    root = ET.parse(panda.source).getroot()
    links = {ln.get("name"): ln for ln in root.iter("link")}
    hand = ("panda_hand", "panda_leftfinger", "panda_rightfinger", "panda_hand_tcp")
    expected = sum(
        _urdf_inertia(links[n]).mass for n in hand if links[n].find("inertial") is not None
    )
    out, mass = without_subtree(panda, "panda_hand")
    assert mass == pytest.approx(expected, abs=1e-12) and 0.7 < mass < 0.8
    total = sum(b.mass for b in panda.model.inertias[1:])
    assert sum(b.mass for b in out.model.inertias[1:]) == pytest.approx(total - expected)
    # link 7's body is the URDF's link 7 alone (its frame is joint 7's)
    assert out.model.inertias[7].isApprox(_urdf_inertia(links["panda_link7"]), 1e-9)
    assert all(out.model.inertias[j].isApprox(panda.model.inertias[j]) for j in range(1, 7))
    assert consistency_margin(out.model.inertias[7]) > 0


def test_remove_tool_refusals(panda, two_link):
    with pytest.raises(ReplearnError, match="moved by the joint"):
        without_subtree(panda, "panda_link7")
    with pytest.raises(ReplearnError, match="no link 'gripper'"):
        without_subtree(panda, "gripper")
    with pytest.raises(ReplearnError, match="needs the robot's URDF"):
        without_subtree(Robot(pin.Model(two_link.model), "no file"), "link2")


def test_tool_generalises_the_payload(panda):
    sphere = with_tool(panda, Tool(1.5))
    assert np.allclose(sphere.parameters, panda.with_payload(1.5).parameters, atol=1e-12)
    tool = parse_tool("0.8:c=0,0,0.1:i=2e-3,2e-3,1e-3:frame=panda_link7")
    out = with_tool(panda, tool)
    q = panda.reference
    # gravity: the tool's weight at its centre, J_c^T m g
    centre = tool.body().lever
    frame = panda.model.frames[panda.model.getFrameId("panda_link7")]
    model = pin.Model(panda.model)
    model.addFrame(
        pin.Frame(
            "c",
            frame.parentJoint,
            frame.placement * pin.SE3(np.eye(3), centre),
            pin.FrameType.OP_FRAME,
        )
    )
    data = model.createData()
    J = pin.computeFrameJacobian(model, data, q, model.getFrameId("c"), pin.LOCAL_WORLD_ALIGNED)[:3]
    weight = J.T @ np.array([0, 0, 0.8 * 9.81])
    assert np.allclose(out.gravity(q) - panda.gravity(q), weight, atol=1e-9)
    with pytest.raises(ReplearnError, match="triangle|not a body"):
        parse_tool("1:i=1,1,3")
    with pytest.raises(ReplearnError, match="--tool"):
        parse_tool("heavy")


# -- friction ---------------------------------------------------------------------------------


def test_panda_friction_preset_is_the_published_model():
    f = PANDA_FRICTION
    v = np.linspace(-2, 2, 41)[:, None]
    A, s, o = f.amplitude, f.slope, f.offset
    by_hand = A / (1 + np.exp(-s * (v + o))) - A / (1 + np.exp(-s * o))  # Gaz et al.'s form
    assert np.allclose(f.torque(v), by_hand, atol=1e-12)
    assert np.allclose(f.torque(np.zeros(7)), 0.0)
    forward, backward = f.levels()
    mean = 0.5 * (forward + backward)  # F_c / 2, the Coulomb level: 0.15-0.64 N m
    assert np.allclose(forward + backward, A)
    assert 0.15 <= mean.min() and mean.max() <= 0.65
    assert np.all(forward != backward)  # the offset makes it asymmetric
    assert np.all(f.torque(np.full(7, 0.5)) > 0) and np.all(f.torque(np.full(7, -0.5)) < 0)
    assert parse_friction("panda") is PANDA_FRICTION


def test_coulomb_form_is_viscous_plus_smoothed_coulomb():
    f = parse_friction("coulomb:fc=0.5,0.3:fv=0.1:vs=0.02")
    v = np.linspace(-1, 1, 21)[:, None] * np.ones(2)
    expected = 0.1 * v + np.array([0.5, 0.3]) * np.tanh(v / 0.02)
    assert np.allclose(f.torque(v), expected, atol=1e-12)
    s = parse_friction("sigmoid:fc=1:s=10:offset=0.05:fv=0.2")
    assert s.torque(np.zeros(1))[0] == pytest.approx(0.0, abs=1e-15)
    assert s.for_joints(3).dof == 3
    with pytest.raises(ReplearnError, match="7 joints"):
        PANDA_FRICTION.for_joints(6)
    for bad in ("stick", "coulomb:fv=1", "sigmoid:fc=1", "coulomb:fc=-1", "coulomb:fc=1:s=2"):
        with pytest.raises(ReplearnError):
            parse_friction(bad)


def test_a_friction_form_without_a_value_it_needs_says_which():
    for text, said in (("coulomb:fv=1", "fc= is missing (coulomb needs it)"),
                       ("sigmoid:fv=1", "fc= and s= are missing (sigmoid needs it)")):  # fmt: skip
        with pytest.raises(ReplearnError) as caught:
            parse_friction(text)
        line = str(caught.value)
        assert said in line and "panda" not in line, line  # its own form, not the grammar


def test_friction_plant_takes_the_friction_from_the_command(panda):
    plant, rigid = JointFrictionPlant(panda, PANDA_FRICTION), RigidPlant(panda)
    rng = np.random.default_rng(0)
    x = np.concatenate([panda.reference, rng.uniform(-1, 1, 7)])
    u = rng.uniform(-5, 5, 7)
    assert np.allclose(
        plant.derivative(x, u), rigid.derivative(x, u - PANDA_FRICTION.torque(x[7:]))
    )
    # energy: with u = g(q), friction only takes power out
    tau_f = PANDA_FRICTION.torque(x[7:])
    assert tau_f @ x[7:] > 0


# -- armature ---------------------------------------------------------------------------------


def test_armature_adds_to_the_mass_matrix_diagonal(panda):
    arm = np.linspace(0.05, 0.2, 7)
    out = with_armature(panda, arm)
    for q in _postures(panda, 5):
        assert np.allclose(out.mass_matrix(q) - panda.mass_matrix(q), np.diag(arm), atol=1e-12)
        v, u = np.zeros(7), np.ones(7)
        a = out.forward_dynamics(q, v, u)
        assert np.allclose(out.mass_matrix(q) @ a + out.nonlinear_effects(q, v), u, atol=1e-9)
    assert np.all(panda.model.armature == 0)  # the robot given is not changed
    with pytest.raises(ReplearnError, match="one per joint"):
        with_armature(panda, [0.1, 0.2])


# -- delays and encoder rounding --------------------------------------------------------------


def _trial(robot, settings, u=None, duration=0.3):
    traj = polynomial([[c, 0.4, -0.3] for c in robot.reference], duration)
    rng = np.random.default_rng(3)
    u = rng.uniform(-3, 3, (traj.steps, robot.dof)) if u is None else u
    plant = RigidPlant(robot)
    return run_trial(plant, Commands(u), traj, 1, settings), u


def test_measure_delay_shifts_the_measured_series_exactly(two_link):
    base, u = _trial(two_link, TrialSettings(saturate=False))
    for k in (1, 2):
        late, _ = _trial(two_link, TrialSettings(saturate=False, measure_delay=k), u)
        assert np.array_equal(late.q, base.q)  # the same motion: a fixed command
        assert np.array_equal(late.q_measured[k:], late.q[:-k])
        assert np.array_equal(late.v_measured[k:], late.v[:-k])
        assert np.array_equal(late.q_measured[:k], np.repeat(late.q[:1], k, axis=0))


def test_command_delay_applies_the_command_k_samples_late(two_link):
    base, u = _trial(two_link, TrialSettings(saturate=False))
    for k in (1, 2):
        late, _ = _trial(two_link, TrialSettings(saturate=False, command_delay=k), u)
        shifted = np.vstack([np.repeat(u[:1], k, axis=0), u[:-k]])
        by_hand, _ = _trial(two_link, TrialSettings(saturate=False), shifted)
        assert np.array_equal(late.q, by_hand.q)
        assert np.array_equal(late.u, u)  # recorded as sent
        assert not np.allclose(late.q, base.q)


def test_a_delay_as_long_as_the_trial_is_refused(two_link):
    """A delay of the whole trial would run it on the first reading (or command) alone."""
    steps = _trial(two_link, TrialSettings(saturate=False, measure_delay=2))[0].u.shape[0]
    for name in ("measure_delay", "command_delay"):
        with pytest.raises(ReplearnError, match=f"{name} {steps} samples is not shorter"):
            _trial(two_link, TrialSettings(saturate=False, **{name: steps}))


def test_encoder_rounding(two_link):
    res = 1e-4
    trial, _ = _trial(two_link, TrialSettings(saturate=False, resolution=res))
    counts = trial.q_measured / res
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    assert np.abs(trial.q_measured - trial.q).max() <= res / 2 + 1e-12
    assert np.array_equal(trial.v_measured, trial.v)
    noisy, _ = _trial(
        two_link, TrialSettings(saturate=False, resolution=res, noise=MeasurementNoise())
    )
    counts = noisy.q_measured / res
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    with pytest.raises(ReplearnError, match="measure_delay"):
        TrialSettings(measure_delay=-1)


# -- the run description ----------------------------------------------------------------------

ALL = {
    "robot": "panda",
    "perturb": 0.3,
    "robot_seed": 4,
    "tool": "0.3:c=0,0,0.05",
    "remove_tool": "panda_hand",
    "joint_friction": "panda",
    "armature": (0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05),
    "measure_delay": 1,
    "command_delay": 2,
    "encoder_resolution": 1e-5,
}


def test_config_round_trip_and_refusals():
    import tomllib

    config = RunConfig(**ALL)
    assert RunConfig.from_dict(tomllib.loads(config.to_toml())) == config
    assert RunConfig.from_dict(config.to_dict()) == config
    for bad in (
        {"perturb": 0.95},
        {"measure_delay": -1},
        {"tool": "heavy"},
        {"joint_friction": "stick"},
        {"joint_friction": "panda", "friction": True},
        {"perturb": 0.1, "simulator": "mujoco"},
        {"armature": 0.1, "flexible": "1e4"},
    ):
        with pytest.raises(ReplearnError):
            replearn.runs.api.config_of("panda", **bad)
    # the delays batch (replearn.runs.lockstep): the same for every run of a batch
    assert refusal(RunConfig(controller="pd-feedforward", measure_delay=1)) is None


def test_cli_flags_give_the_config():
    from replearn.cli.parser import build_parser, config_from_args

    args = build_parser().parse_args(
        ["run", "panda", "--remove-tool", "panda_hand", "--joint-friction", "panda",
         "--armature", "0.1", "--measure-delay", "1", "--perturb", "0.3"]
    )  # fmt: skip
    config = config_from_args(args)
    assert (config.remove_tool, config.joint_friction, config.armature) == (
        "panda_hand",
        "panda",
        0.1,
    )
    assert (config.measure_delay, config.perturb) == (1, 0.3)


def test_the_model_never_sees_the_differences():
    plain, real = build(RunConfig(robot="panda")), build(RunConfig(**ALL))
    assert np.array_equal(real.nominal.parameters, plain.nominal.parameters)
    assert np.all(real.nominal.model.armature == 0)
    assert isinstance(real.plant, JointFrictionPlant)
    assert not np.allclose(real.plant.robot.parameters, plain.plant.robot.parameters)
    hand = without_subtree(load_robot("panda"), "panda_hand")[1]
    masses = [sum(b.mass for b in r.plant.robot.model.inertias[1:]) for r in (plain, real)]
    assert abs(masses[1] - (masses[0] - hand + 0.3)) <= 0.3 * masses[0]


def test_a_realistic_run_is_finite_and_reproducible():
    fields = dict(ALL, trials=3, duration=0.5, controller="pd-feedforward", model_error=0.0)
    a, b = replearn.run(RunConfig(**fields)), replearn.run(RunConfig(**fields))
    rms = [t.metrics()["rms_error"] for t in a.trials]
    assert np.all(np.isfinite(rms))
    assert rms == [t.metrics()["rms_error"] for t in b.trials]
    assert np.array_equal(a.trials[-1].q, b.trials[-1].q)
    c = replearn.run(RunConfig(**dict(fields, robot_seed=5)))
    assert not np.array_equal(a.trials[-1].q, c.trials[-1].q)


def test_hand_less_panda_with_the_stock_model():
    """`replearn run panda --remove-tool panda_hand`: the true robot lacks 0.76 kg at the wrist."""
    built = build(RunConfig(robot="panda", remove_tool="panda_hand", model_error=0.0))
    q = built.nominal.reference
    drop = built.nominal.gravity(q) - built.plant.robot.gravity(q)
    assert np.abs(drop).max() > 0.5  # N m of the hand's weight the model still compensates
    assert pseudo_inertia(built.plant.robot.model.inertias[7])[3, 3] == pytest.approx(0.735522)


def test_a_sweep_row_holds_the_per_joint_armature():
    pa = pytest.importorskip("pyarrow")
    from replearn.sweep.spec import Run
    from replearn.sweep.store import Layout

    runs = [
        Run(0, "a", {}, RunConfig(robot="panda", armature=0.1)),
        Run(1, "b", {}, RunConfig(robot="panda", armature=(0.1,) * 7)),
        Run(2, "c", {}, RunConfig(robot="panda")),
    ]
    layout = Layout.of(runs)
    rows = [layout.row(r, {"status": "ok"}) for r in runs]
    table = pa.Table.from_pylist(rows, schema=layout.schema)
    assert table.column("armature").to_pylist() == [[0.1], [0.1] * 7, None]


# -- a delay the law is told (known_delay) ----------------------------------------------------


def test_delayed_motion_reference_and_trial_shift_exactly(two_link):
    from replearn.motion.reference import Reference

    trial, _ = _trial(two_link, TrialSettings(saturate=False, measure_delay=1))
    traj = trial.desired
    force = np.linspace(0.0, 1.0, traj.t.size)[:, None]
    assert traj.delayed(0) is traj and trial.as_told(0) is trial
    for k in (1, 3):
        late = traj.delayed(k)
        assert np.array_equal(late.t, traj.t)
        assert late.name == f"{traj.name}, {k} {'sample' if k == 1 else 'samples'} late"
        for x, y in ((late.q, traj.q), (late.v, traj.v), (late.a, traj.a)):
            assert np.array_equal(x[k:], y[:-k])
            assert np.array_equal(x[:k], np.repeat(y[:1], k, axis=0))
        ref = Reference(traj, force).delayed(k)
        assert np.array_equal(ref.force[k:], force[:-k]) and np.all(ref.force[:k] == force[0])
        told = trial.as_told(k)
        assert np.array_equal(told.desired.q, late.q)
        for f in ("q", "v", "q_measured", "v_measured", "u", "u_feedback", "u_feedforward"):
            assert getattr(told, f) is getattr(trial, f)  # the same series, not copies
    # the law told of a 1-sample delay sees its late reading against the late motion
    told = trial.as_told(1)
    assert np.array_equal(told.measured_error[1:], trial.error[:-1])


def _floor(history, k):
    """RMS(q_d' k dt): where a law that ignores a k-sample measure delay settles, rad."""
    return float(np.sqrt(np.mean(np.square(history.trials[0].desired.v * k * history.dt))))


@pytest.mark.parametrize("law", ["two-mode", "norm-optimal"])
def test_a_known_measure_delay_is_learnt_away(law):
    """measure_delay 1: told, the true error falls far below RMS(q_d' dt); not told, it stalls."""
    runs = {
        told: replearn.run("two_link_ch4", controller=law, trials=6, duration=0.6,
                           model_error=0.0, measure_delay=1, known_delay=told)  # fmt: skip
        for told in (0, 1)
    }
    floor = _floor(runs[0], 1)
    blind, known = (runs[t].summaries[-1].rms_error for t in (0, 1))
    assert blind > 0.8 * floor  # stalls at its floor
    assert known < 0.05 * floor and known < 0.05 * runs[1].summaries[0].rms_error
    # what the History records: the true desired motion and state, the late readings
    h = runs[1]
    trial = h.trials[-1]
    assert np.array_equal(trial.desired.q, build(h.config).trajectory.q)
    assert np.array_equal(trial.q_measured[1:], trial.q[:-1])
    assert h.summaries[-1].rms_error == float(np.sqrt(np.mean((trial.q - trial.desired.q) ** 2)))


def test_known_delay_refusals_and_flags():
    from replearn.cli.parser import build_parser, config_from_args
    from replearn.runs.loop import learn

    for bad in (-1, 1001, 0.5):
        with pytest.raises(ReplearnError, match="known_delay") as exc:
            replearn.runs.api.config_of("two_link_ch4", known_delay=bad)
        assert "\n" not in str(exc.value)
    built = build(RunConfig())
    with pytest.raises(ReplearnError, match="known_delay is a whole number of samples >= 0"):
        learn(built.plant, built.law, built.reference, built.nominal, known_delay=-1)
    args = build_parser().parse_args(["run", "--known-delay", "2", "--measure-delay", "2"])
    config = config_from_args(args)
    assert (config.known_delay, config.measure_delay) == (2, 2)
    assert RunConfig.from_dict(config.to_dict()) == config
    assert RunConfig().known_delay == 0 and build(config).told.trajectory.name.endswith("late")


def test_offline_learn_with_a_known_delay_is_the_simulated_learn(tmp_path):
    """A robot's late readings logged and learnt with --known-delay give the run's memory."""
    from replearn.cli import main
    from replearn.controllers.memory import read_memory

    h = replearn.run("two_link_ch4", controller="two-mode", trials=2, duration=0.4,
                     measure_delay=1, known_delay=1, save_memory=tmp_path / "sim.npz",
                     save_last=True)  # fmt: skip
    cfg = tmp_path / "run.json"
    cfg.write_text(h.config.with_changes(trials=1, known_delay=0, measure_delay=0).to_json())
    base = ["learn", "--config", str(cfg), "--known-delay", "1"]
    assert main([*base, "--save-memory", str(tmp_path / "m0.npz")]) == 0
    names = h.true_robot.joint_names
    for k, trial in enumerate(h.trials, start=1):
        u = np.vstack([trial.u, np.zeros((1, len(names)))])
        rows = np.column_stack([trial.t, trial.q_measured, trial.v_measured, u])  # as read
        head = ",".join(["t"] + [f"{p}_{n}" for p in ("q", "dq", "u") for n in names])
        log = tmp_path / f"log{k}.csv"
        np.savetxt(log, rows, delimiter=",", header=head, comments="", fmt="%.17g")
        args = [*base, "--trial", str(log), "--memory", str(tmp_path / f"m{k - 1}.npz"),
                "--save-memory", str(tmp_path / f"m{k}.npz")]  # fmt: skip
        assert main(args) == 0
    simulated, _, _ = read_memory(tmp_path / "sim.npz")
    offline, meta, _ = read_memory(tmp_path / "m2.npz")
    assert meta["trials"] == 2 and meta["motion"].endswith("1 sample late")
    assert np.max(np.abs(simulated["memory"] - offline["memory"])) <= 1e-12
    # a memory learnt on the late motion is not loaded into a run told of no delay
    with pytest.raises(ReplearnError, match="1 sample late"):
        replearn.run(h.config.with_changes(known_delay=0, memory=str(tmp_path / "sim.npz")))


def test_a_known_delay_as_long_as_the_trial_is_refused():
    """Told a delay of the whole trial, the law would be given the motion's start alone."""
    config = RunConfig(robot="two_link_ch4", duration=0.3, trials=1)
    steps = build(config).trajectory.steps
    with pytest.raises(ReplearnError, match=f"known_delay {steps} samples is not shorter") as exc:
        replearn.run(config.with_changes(known_delay=steps))
    assert "\n" not in str(exc.value)
    assert len(replearn.run(config.with_changes(known_delay=steps - 1))) == 1
