"""Load a robot: a URDF path, an arm in ``replearn/robots/``, or an example-robot-data name."""

from __future__ import annotations

import difflib
import importlib.resources
import warnings
from collections.abc import Sequence
from os.path import join
from pathlib import Path

import numpy as np
import pinocchio as pin

from replearn.errors import ReplearnError, ReplearnWarning
from replearn.model.robot import Robot
from replearn.model.urdf_check import build_model, check_model, check_urdf, element_lines, read_urdf
from replearn.model.urdf_read import Urdf

#: The thesis arms, package data of replearn (found by importlib.resources, so that a
#: non-editable install has them too).
ROBOTS_DIR = Path(str(importlib.resources.files("replearn.robots")))

#: example-robot-data names that are serial arms (what `replearn robots` offers). Any other
#: name of example_robot_data.ROBOTS still loads if it is a fixed-base tree.
ARMS = (
    "panda",
    "ur3",
    "ur5",
    "ur10",
    "xarm7",
    "kinova",
    "z1",
    "talos_arm",
    "so100",
    "so101",
    "double_pendulum",
    "double_pendulum_continuous",
    "bravo7_no_ee",
    "finger_edu",
    "asr_twodof",
)

# example-robot-data 5.0.0 maps "ur3" to the UR5's file; its own ur3_robot.urdf is right.
_ERD_FILE_FIXES = {"ur3": ("ur_description/urdf/ur3_robot.urdf", "ur_description/srdf/ur3.srdf")}

#: Joint names with these substrings are a gripper's, locked by default.
GRIPPER_HINTS = ("finger", "gripper")


def shipped_robots() -> list[str]:
    """Names of the URDFs in ``replearn/robots/`` (file names without ``.urdf``)."""
    return sorted(p.stem for p in ROBOTS_DIR.glob("*.urdf"))


def example_robot_names() -> list[str]:
    """Every name example-robot-data knows."""
    from example_robot_data.robots_loader import ROBOTS

    return sorted(ROBOTS)


def _erd_package_dirs(root: Path) -> list[str]:
    """Where example-robot-data's ``package://example-robot-data/robots/...`` meshes resolve."""
    return [str(root), str(root.parent), str(root.parent.parent)]


def _resolve(x: str | Path) -> tuple[Path, list[str], Path | None, str]:
    """(URDF path, package dirs, SRDF path or None, display name) for what the user gave."""
    text = str(x)
    path = Path(text).expanduser()
    if path.suffix.lower() == ".urdf" or path.exists() or "/" in text:
        return path, [str(path.resolve().parent)], None, path.stem
    shipped = ROBOTS_DIR / f"{text}.urdf"
    if shipped.is_file():
        return shipped, [str(ROBOTS_DIR)], None, text
    from example_robot_data.robots_loader import ROBOTS, getModelPath

    if text in ROBOTS:
        loader = ROBOTS[text]
        if text in _ERD_FILE_FIXES:
            urdf_sub, srdf_sub = _ERD_FILE_FIXES[text]
            root = Path(getModelPath(urdf_sub)).resolve()
            return root / urdf_sub, _erd_package_dirs(root), root / srdf_sub, text
        if not loader.urdf_filename:
            raise ReplearnError(
                f"example-robot-data's '{text}' comes as SDF, not URDF; replearn reads URDF. "
                f"Pick another robot (`replearn robots`)."
            )
        urdf_sub = join(loader.path, loader.urdf_subpath, loader.urdf_filename)
        root = Path(getModelPath(urdf_sub)).resolve()
        srdf = None
        if loader.srdf_filename:
            srdf = root / loader.path / loader.srdf_subpath / loader.srdf_filename
        return root / urdf_sub, _erd_package_dirs(root), srdf, text
    known = shipped_robots() + example_robot_names()
    close = difflib.get_close_matches(text, known, n=5, cutoff=0.5)
    hint = f" Did you mean: {', '.join(close)}?" if close else ""
    raise ReplearnError(
        f"unknown robot '{text}': not a file, not in replearn/robots/, not an example-robot-data "
        f"name.{hint} `replearn robots` lists them all."
    )


def load_robot(
    x: str | Path,
    *,
    lock: Sequence[str] = (),
    lock_gripper: bool = True,
    ee_frame: str | None = None,
) -> Robot:
    """Load a fixed-base serial robot for simulation and control.

    Args:
        x: a path to a URDF file, the name of a robot in ``replearn/robots/``
            (``two_link_ch4``, ...), or an example-robot-data name (``panda``, ``ur5``, ...).
        lock: names of joints to hold fixed at the robot's reference posture.
        lock_gripper: also lock joints whose names say they move a gripper's fingers.
        ee_frame: the end-effector frame; by default a frame named like one on the last
            joint's body.

    Returns:
        The robot, with a floating root (if the URDF has one) fixed to the world. Meshes are
        not read: they are for display only (:mod:`replearn.viz`).

    Raises:
        ReplearnError: the file does not exist or parse, an element is malformed (named with
            its line), Pinocchio's reader reported an error or built something other than the
            file says, a mass or inertia is impossible, a moving joint has a <mimic>, nothing
            moves, a locked joint does not exist, or a joint moves no inertia.

    Warns:
        ReplearnWarning: a joint's effort or velocity limit of 0 is read as no limit.
    """
    path, package_dirs, srdf, name = _resolve(x)
    label = str(path)
    urdf = read_urdf(path, label)
    check_urdf(urdf, label)
    model = build_model(path, label)
    check_model(model, urdf, label, path)
    robot = robot_from_model(
        model,
        name,
        source=label,
        srdf=srdf,
        package_dirs=package_dirs,
        lock=lock,
        lock_gripper=lock_gripper,
        ee_frame=ee_frame,
    )
    _check_mimic(urdf, robot, label, path)
    return robot


def _check_mimic(urdf: Urdf, robot: Robot, label: str, path: Path) -> None:
    """Refuse a <mimic> joint that still moves: Pinocchio cannot simulate one.

    Pinocchio builds mimic joints (``mimic=True``) but its forward dynamics (ABA) and its
    joint-torque regressor refuse them, so replearn reads the file without mimic. A mimic
    joint that is locked (a gripper's, by default) is harmless. A gripper's mimic joint kept
    moving with ``lock_gripper=False`` moves on its own, which is said with a warning.
    """
    moving = [j for j in urdf.robot.joints if j.mimic is not None and j.name in robot.joint_names]
    if not moving:
        return
    fingers = [j.name for j in moving if any(h in j.name.lower() for h in GRIPPER_HINTS)]
    others = [j for j in moving if j.name not in fingers]
    if others:
        joint = others[0]
        mimicked = joint.mimic.joint if joint.mimic is not None else None
        line = element_lines(path).get(("joint", joint.name))
        at = f" line {line}" if line is not None else ""
        raise ReplearnError(
            f"{label}{at}: joint '{joint.name}' mimics '{mimicked}' (<mimic>), which "
            f"Pinocchio {pin.__version__} cannot simulate (its forward dynamics, ABA, refuses "
            f"mimic joints). Make '{joint.name}' fixed, delete its <mimic> to make it an "
            f"independent joint, or lock it (lock=['{joint.name}'], --lock)."
        )
    warnings.warn(
        f"{label}: gripper joint(s) {', '.join(fingers)} mimic another joint (<mimic>) but "
        "move on their own here (Pinocchio cannot simulate mimic joints); lock them "
        "(lock_gripper=True, the default) to hold the gripper closed.",
        ReplearnWarning,
        stacklevel=3,
    )


def robot_from_model(
    model: pin.Model,
    name: str,
    *,
    source: str | None = None,
    srdf: Path | None = None,
    package_dirs: Sequence[str] = (),
    lock: Sequence[str] = (),
    lock_gripper: bool = True,
    ee_frame: str | None = None,
) -> Robot:
    """Lock joints, check that the mass matrix is regular, and wrap a Pinocchio model."""
    label = source or name
    reference = pin.neutral(model)
    if srdf is not None and srdf.is_file():
        try:
            pin.loadReferenceConfigurations(model, str(srdf), False)
            for key in ("default", "home", "ready", "half_sitting", "straight"):
                if key in model.referenceConfigurations:
                    reference = model.referenceConfigurations[key].copy()
                    break
        except Exception:  # an SRDF that disagrees with the URDF only costs the posture
            reference = pin.neutral(model)
    joint_names = [model.names[i] for i in range(1, model.njoints)]
    missing = [n for n in lock if n not in joint_names]
    if missing:
        raise ReplearnError(
            f"{label}: cannot lock {missing}: no such moving joint (fixed joints are fixed "
            f"already). Pick names from: {', '.join(joint_names)}."
        )
    to_lock = set(lock)
    gripper = set()
    for i, joint in enumerate(model.joints[1:], start=1):
        lowered = model.names[i].lower()
        if joint.nv != 1:  # floating or planar roots are fixed to the world
            to_lock.add(model.names[i])
        elif lock_gripper and any(h in lowered for h in GRIPPER_HINTS):
            gripper.add(model.names[i])  # grippers are held closed
    # A robot that is all "finger" (finger_edu) is not an arm with a gripper: keep it moving.
    auto_locked: tuple[str, ...] = ()
    if len(to_lock | gripper) < model.njoints - 1:
        auto_locked = tuple(sorted(gripper - set(lock)))
        to_lock |= gripper
    locked = None
    if to_lock:
        if len(to_lock) == model.njoints - 1:
            raise ReplearnError(
                f"{label}: locking {sorted(to_lock)} leaves no moving joint. Unlock one "
                "(lock_gripper=False, or fewer names in lock)."
            )
        full_reference = reference.copy()
        full_model = model
        ids = [full_model.getJointId(n) for n in to_lock]
        model = pin.buildReducedModel(_unclash_joint_frames(full_model, ids), ids, full_reference)
        reference = _reduced_reference(full_model, model, full_reference)
        locked = (tuple(sorted(to_lock)), full_reference)
    robot = Robot(
        model,
        name,
        source=source,
        ee_frame=ee_frame,
        reference=None,
        package_dirs=package_dirs,
        locked=locked,
        auto_locked=auto_locked,
    )
    q_ref = _coordinates(robot, reference)
    inside = np.all((q_ref >= robot.limits.lower) & (q_ref <= robot.limits.upper))
    if inside:
        robot.reference = q_ref
    check_regular(robot, label)
    return robot


def _unclash_joint_frames(model: pin.Model, ids: Sequence[int]) -> pin.Model:
    """A copy in which the joints ``ids`` have names no other frame has.

    pin.buildReducedModel looks a locked joint's frame up by name alone and fails when a body
    has the same name (so100: joint and link "gripper"); the joint is renamed "<name>_joint".
    """
    names = [f.name for f in model.frames]
    clashing = [j for j in ids if names.count(model.names[j]) > 1]
    if not clashing:
        return model
    model = pin.Model(model)
    for j in clashing:
        old, new = model.names[j], model.names[j] + "_joint"
        while new in names:
            new += "_"
        model.names[j] = new
        for k, frame in enumerate(model.frames):
            if frame.name == old and frame.type == pin.FrameType.JOINT and frame.parentJoint == j:
                frame.name = new
                model.frames[k] = frame
    return model


def _reduced_reference(full: pin.Model, reduced: pin.Model, q_full: np.ndarray) -> np.ndarray:
    """The reduced model's part of a full-model configuration (joints matched by name)."""
    q = pin.neutral(reduced)
    for j in range(1, reduced.njoints):
        src = full.joints[full.getJointId(reduced.names[j])]
        dst = reduced.joints[j]
        q[dst.idx_q : dst.idx_q + dst.nq] = q_full[src.idx_q : src.idx_q + src.nq]
    return q


def _coordinates(robot: Robot, q_pin: np.ndarray) -> np.ndarray:
    """Our joint coordinates (one per dof) of a Pinocchio configuration."""
    out = np.empty(robot.dof)
    for j in robot.model.joints[1:]:
        if j.nq == 2 and j.nv == 1:
            out[j.idx_v] = np.arctan2(q_pin[j.idx_q + 1], q_pin[j.idx_q])
        else:
            out[j.idx_v : j.idx_v + j.nv] = q_pin[j.idx_q : j.idx_q + j.nq]
    return out


def check_regular(robot: Robot, label: str, samples: int = 3) -> None:
    """Refuse a robot with a joint that moves no inertia: its mass matrix is singular.

    Massless links between joints are normal; what cannot be simulated is a joint whose
    motion moves nothing (M has a zero row). Checked at the reference posture and at a few
    seeded random postures, so that a singularity of one posture does not hide or fake one.

    Raises:
        ReplearnError: naming the joint and what to do.
    """
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(robot.limits.lower), robot.limits.lower, -np.pi)
    hi = np.where(np.isfinite(robot.limits.upper), robot.limits.upper, np.pi)
    postures = [robot.reference] + [rng.uniform(lo, hi) for _ in range(samples)]
    worst = None
    for q in postures:
        M = robot.mass_matrix(q)
        eig, vec = np.linalg.eigh(M)
        scale = max(float(eig[-1]), 1e-300)
        if eig[0] > 1e-10 * scale and eig[0] > 1e-12:
            return
        joint = int(np.argmax(np.abs(vec[:, 0])))
        worst = (joint, eig[0])
    assert worst is not None
    joint, value = worst
    raise ReplearnError(
        f"{label}: joint '{robot.joint_names[joint]}' moves no mass or inertia (the mass matrix "
        f"is singular, smallest eigenvalue {value:.3g}). Give the links it moves an <inertial>, "
        "or lock the joint (lock=[...] in load_robot, --lock on the command line)."
    )
