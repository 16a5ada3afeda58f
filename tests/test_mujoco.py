import re
import sys
from pathlib import Path

import numpy as np
import pytest

import replearn
from replearn.errors import ReplearnError

pytest.importorskip("mujoco")
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def no_dynamics_copy(robot_name, folder):
    """A copy of a robot's URDF with no joint damping or friction."""
    from replearn.model.loading import load_robot

    text = Path(load_robot(robot_name).source).read_text()
    text = re.sub(r"<dynamics[^>]*/>", "", text)
    path = folder / f"{robot_name}_bare.urdf"
    path.write_text(text)
    return path


@pytest.mark.parametrize("robot", ["two_link_ch4", "panda"])
def test_mujoco_and_pinocchio_agree_without_friction(tmp_path, robot):
    urdf = str(no_dynamics_copy(robot, tmp_path))
    kw = dict(controller="pd-feedforward", trials=1, duration=1.0)
    mj = replearn.run(urdf, simulator="mujoco", **kw)
    pn = replearn.run(urdf, **kw)
    diff = np.max(np.abs(mj.trials[0].q - pn.trials[0].q))
    # both RK4 at 1 ms with the command held: the same trial to rounding
    print(f"{robot}: largest |q_mujoco - q_pinocchio| = {diff:.3e} rad")
    assert diff < 1e-9, diff


def test_mujoco_reads_damping_and_friction_from_the_urdf(tmp_path):
    sys.path.insert(0, str(EXAMPLES))
    import mujoco_rounds as ex

    urdf, names, _ = ex.write_robot(tmp_path)
    from replearn.model.loading import load_robot
    from replearn.plants.mujoco import MujocoPlant

    plant = MujocoPlant(load_robot(str(urdf)))
    np.testing.assert_allclose(plant.mj_model.dof_damping, ex.DAMPING)
    np.testing.assert_allclose(plant.mj_model.dof_frictionloss, ex.FRICTION)
    # what the run's header says it simulates beyond the rigid model: the same numbers
    said = plant.simulates
    for what, values in (("viscous damping", ex.DAMPING), ("dry friction", ex.FRICTION)):
        on = np.asarray(values) > 0
        assert f"{what} on {on.sum()} joint(s) ({min(np.asarray(values)[on]):.3g}-" in said


def test_mujoco_run_header_says_what_it_simulates(capsys):
    from replearn.cli import main

    argv = ["run", "two_link_ch4", "--plant", "mujoco", "--trials", "1", "--duration", "0.2"]
    assert main([*argv, "--quiet"]) == 0
    header = capsys.readouterr().out.splitlines()[1]
    assert header.startswith("two_link_ch4") and "; plant: MuJoCo's RK4 of the URDF" in header


def test_mujoco_refuses_a_payload():
    with pytest.raises(ReplearnError, match="payload"):
        replearn.run("two_link_ch4", simulator="mujoco", payload=1.0, trials=1, duration=0.2)


def test_learn_refuses_a_log_without_a_column(tmp_path, capsys):
    from replearn.cli import main

    cfg = tmp_path / "run.toml"
    cfg.write_text('robot = "two_link_ch4"\ncontroller = "pd-feedforward"\nduration = 0.2\n')
    log = tmp_path / "log.csv"
    log.write_text("t,q_joint1\n0,0\n")
    assert main(["learn", "--config", str(cfg), "--trial", str(log)]) == 2
    capsys.readouterr()
    assert main(["learn", "--config", str(cfg), "--out", str(tmp_path / "ff.csv")]) == 0
    assert (tmp_path / "ff.csv").read_text().startswith("t,")
    said = capsys.readouterr().out
    rows = len((tmp_path / "ff.csv").read_text().splitlines()) - 1
    what = f"the feedforward of trial 1, {rows} samples x 2 joints, N m"
    assert said == f"wrote {tmp_path / 'ff.csv'} ({what}).\n"
    assert main(["learn", "--config", str(cfg)]) == 0
    assert capsys.readouterr().out.startswith("nothing written: give --out")


def test_offline_learn_is_the_simulated_learn(tmp_path):
    """A simulated trial written as a log and learnt offline gives the run's next table."""
    from replearn.cli import main

    h = replearn.run("two_link_ch4", controller="two-mode", trials=2, duration=0.5,
                     save_memory=tmp_path / "sim.npz", save_last=True)  # fmt: skip
    cfg = tmp_path / "run.json"
    cfg.write_text(h.config.with_changes(trials=1).to_json())
    assert main(["learn", "--config", str(cfg), "--save-memory", str(tmp_path / "m0.npz")]) == 0
    names = h.true_robot.joint_names
    for k, trial in enumerate(h.trials, start=1):
        u = np.vstack([trial.u, np.zeros((1, len(names)))])
        rows = np.column_stack([trial.t, trial.q, trial.v, u])
        head = ",".join(["t"] + [f"{p}_{n}" for p in ("q", "dq", "u") for n in names])
        log = tmp_path / f"log{k}.csv"
        np.savetxt(log, rows, delimiter=",", header=head, comments="", fmt="%.17g")
        args = ["learn", "--config", str(cfg), "--trial", str(log),
                "--memory", str(tmp_path / f"m{k - 1}.npz"),
                "--save-memory", str(tmp_path / f"m{k}.npz")]  # fmt: skip
        assert main(args) == 0
    from replearn.controllers.memory import read_memory

    simulated, _, _ = read_memory(tmp_path / "sim.npz")
    offline, meta, _ = read_memory(tmp_path / "m2.npz")
    assert meta["trials"] == 2
    assert np.max(np.abs(simulated["memory"] - offline["memory"])) <= 1e-12


@pytest.mark.slow
def test_example_rounds_through_files(tmp_path):
    """10 rounds in MuJoCo through files only; the same as one replearn run --plant mujoco."""
    sys.path.insert(0, str(EXAMPLES))
    import mujoco_rounds as ex

    result = ex.main([str(tmp_path), "--rounds", "10", "--check"])
    assert result["rounds"][-1] <= 0.1 * result["rounds"][0]
    assert result["max_difference"] <= 1e-9


@pytest.mark.slow
def test_friction_breaks_computed_torque_and_learning_recovers(tmp_path):
    sys.path.insert(0, str(EXAMPLES))
    import mujoco_rounds as ex

    urdf, _, _ = ex.write_robot(tmp_path)
    motion, _ = ex.write_motion(tmp_path, 7)
    kw = dict(motion=str(motion), trials=1)
    clean = replearn.run(str(urdf), controller="computed-torque", **kw).metrics()[0]["rms_error"]
    rough = replearn.run(str(urdf), controller="computed-torque", friction=True, **kw)
    rough_rms = rough.metrics()[0]["rms_error"]
    learnt = replearn.run(str(urdf), controller="pd-feedforward", friction=True,
                          motion=str(motion), trials=10)  # fmt: skip
    assert rough_rms > 5 * clean
    assert learnt.metrics()[-1]["rms_error"] < clean
