"""MuJoCo plays "the robot"; ``replearn learn`` turns each trial's log into the next feedforward.

Everything that runs a trial here uses only mujoco and numpy: a plain PD plus a feedforward
table read from a CSV file, the way a robot's own controller would play it, logging
t, q, q' and the applied torque to CSV. Nothing of replearn's learning is imported: each
round is handed to the command line,

    replearn learn --config run.toml --trial log_K.csv --memory mem_K.npz
        --out ff_K+1.csv --save-memory mem_K+1.npz

The robot is example-robot-data's Panda, modified in a copy (``panda_friction.urdf``): the
gripper's finger joints made fixed (the arm's 7 joints move), visuals and collisions removed
(MuJoCo needs no meshes for dynamics), and joint damping and dry friction added (the original
has damping 0.003 and no friction): damping 0.5 N m s/rad and friction 0.8 N m on joints 1-4,
0.2 and 0.3 on joints 5-7. The controller's model is the Panda with a 0.2 model error.

Run:  python examples/mujoco_rounds.py [FOLDER] [--rounds 10] [--check]
(``--check`` also runs the same rounds in one ``replearn run --plant mujoco`` and compares.)
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

#: per joint: damping (N m s/rad) and dry friction (N m) added to the copy of the Panda.
DAMPING = [0.5, 0.5, 0.5, 0.5, 0.2, 0.2, 0.2]
FRICTION = [0.8, 0.8, 0.8, 0.8, 0.3, 0.3, 0.3]
#: the player's PD gains, per joint (N m/rad, N m s/rad); the run's config names the same.
KP = [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0]
KD = [50.0, 50.0, 50.0, 50.0, 20.0, 15.0, 5.0]
DT = 1e-3
DURATION = 2.0


def panda_urdf() -> Path:
    """Example-robot-data's Panda URDF."""
    from example_robot_data.robots_loader import getModelPath

    sub = "panda_description/urdf/panda.urdf"
    return Path(getModelPath(sub)) / sub


def write_robot(folder: Path) -> tuple[Path, list[str], np.ndarray]:
    """The modified copy of the Panda; its moving joints and their effort limits."""
    root = ET.parse(panda_urdf()).getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    names, effort = [], []
    for joint in root.iter("joint"):
        if joint.get("type") == "fixed":
            continue
        if "finger" in joint.get("name", ""):
            joint.set("type", "fixed")
            for tag in ("limit", "dynamics", "axis", "mimic"):
                for el in joint.findall(tag):
                    joint.remove(el)
            continue
        k = len(names)
        names.append(joint.get("name"))
        effort.append(float(joint.find("limit").get("effort")))
        for el in joint.findall("dynamics"):
            joint.remove(el)
        ET.SubElement(joint, "dynamics", damping=repr(DAMPING[k]), friction=repr(FRICTION[k]))
    path = folder / "panda_friction.urdf"
    path.write_text(ET.tostring(root, encoding="unicode"))
    return path, names, np.array(effort)


def write_motion(folder: Path, dof: int) -> tuple[Path, dict[str, np.ndarray]]:
    """A reach out and back from the Panda's ready posture, at rest at both ends (NPZ)."""
    q0 = np.array([0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398])[:dof]
    amplitude = np.array([0.6, 0.4, -0.5, 0.5, 0.6, 0.5, 0.8])[:dof]
    t = np.arange(round(DURATION / DT) + 1) * DT
    w = np.pi / DURATION
    s, ds, dds = np.sin(w * t) ** 2, w * np.sin(2 * w * t), 2 * w**2 * np.cos(2 * w * t)
    motion = {
        "t": t,
        "q": q0 + np.outer(s, amplitude),
        "v": np.outer(ds, amplitude),
        "a": np.outer(dds, amplitude),
    }
    path = folder / "reach.npz"
    np.savez(path, **motion)
    return path, motion


def write_config(folder: Path, robot: Path, motion: Path, rounds: int) -> Path:
    """The run: robot, motion, law and the player's own gains (TOML)."""
    text = f"""robot = "{robot}"
motion = "{motion}"
controller = "pd-feedforward"
trials = {rounds}
dt = {DT!r}
model_error = 0.2
simulator = "mujoco"

[gains]
kp = {KP}
kd = {KD}
beta = 0.9
"""
    path = folder / "run.toml"
    path.write_text(text)
    return path


def play(xml: Path, names: list[str], motion: dict, ff_csv: Path, effort: np.ndarray, log: Path):
    """One trial in MuJoCo (RK4 at dt): PD plus the feedforward table; the log as CSV."""
    model = mujoco.MjModel.from_xml_path(str(xml))
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = DT
    data = mujoco.MjData(model)
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
    qa = np.array([model.jnt_qposadr[j] for j in ids])
    va = np.array([model.jnt_dofadr[j] for j in ids])
    table = np.loadtxt(ff_csv, delimiter=",", skiprows=1)[:, 1:]
    kp, kd = np.array(KP), np.array(KD)
    qd, vd, t = motion["q"], motion["v"], motion["t"]
    N, n = t.size - 1, len(names)
    mujoco.mj_resetData(model, data)
    data.qpos[qa], data.qvel[va] = qd[0], vd[0]
    rows = np.zeros((N + 1, 1 + 3 * n))
    for i in range(N + 1):
        q, v = data.qpos[qa].copy(), data.qvel[va].copy()
        rows[i, 0], rows[i, 1 : 1 + n], rows[i, 1 + n : 1 + 2 * n] = t[i], q, v
        if i == N:
            break
        u = -kp * (q - qd[i]) - kd * (v - vd[i]) + table[i]
        u = np.minimum(np.maximum(u, -effort), effort)
        rows[i, 1 + 2 * n :] = u
        data.qfrc_applied[va] = u
        mujoco.mj_step(model, data)
    header = ",".join(["t"] + [f"{k}_{j}" for k in ("q", "dq", "u") for j in names])
    np.savetxt(log, rows, delimiter=",", header=header, comments="", fmt="%.17g")
    e = rows[:, 1 : 1 + n] - qd
    return float(np.sqrt(np.mean(e**2)))


def replearn(*args: str) -> None:
    """The command line, as a user would call it."""
    subprocess.run([sys.executable, "-m", "replearn.cli", *args], check=True)


def main(argv: list[str] | None = None) -> dict:
    """Run the rounds; returns the RMS error of each (and of the one-run check)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", nargs="?", default="mujoco_rounds")
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--check", action="store_true", help="compare with one replearn run")
    args = ap.parse_args(argv)
    folder = Path(args.folder).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    urdf, names, effort = write_robot(folder)
    motion_path, motion = write_motion(folder, len(names))
    config = write_config(folder, urdf, motion_path, args.rounds)
    f = lambda name, k: str(folder / f"{name}_{k}.{'npz' if name == 'mem' else 'csv'}")  # noqa: E731
    replearn("learn", "--config", str(config), "--out", f("ff", 1), "--save-memory", f("mem", 1))
    errors = []
    for k in range(1, args.rounds + 1):
        errors.append(play(urdf, names, motion, Path(f("ff", k)), effort, Path(f("log", k))))
        print(f"round {k}: RMS error {errors[-1]:.6e} rad", flush=True)
        replearn(
            "learn", "--config", str(config), "--trial", f("log", k), "--memory", f("mem", k),
            "--out", f("ff", k + 1), "--save-memory", f("mem", k + 1),
        )  # fmt: skip
    result = {"rounds": errors, "ratio": errors[-1] / errors[0]}
    if args.check:
        out = folder / "one_run.json"
        replearn("run", "--config", str(config), "--json", str(out), "--quiet")
        run = [m["rms_error"] for m in json.loads(out.read_text())["trials"]]
        result["one_run"] = run
        result["max_difference"] = float(np.max(np.abs(np.array(run) - np.array(errors))))
        print(f"one replearn run: largest difference {result['max_difference']:.3e} rad")
    print(f"round {args.rounds} / round 1: {result['ratio']:.4f}")
    (folder / "rounds.json").write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
