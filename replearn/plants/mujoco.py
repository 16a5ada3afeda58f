"""The same URDF simulated by MuJoCo: a plant that is not our model (``--plant mujoco``).

The URDF is read again from ``robot.source`` and given to MuJoCo without its visuals and
collision shapes (they do nothing for the dynamics, and their meshes need not be found);
joints that replearn locked (a gripper's, or ``--lock``) become fixed joints at the posture
they are locked at. MuJoCo reads each joint's ``<dynamics damping friction>`` itself
(viscous damping and ``frictionloss``, a dry friction it solves as a constraint); the
armature (rotor inertia) is Pinocchio's ``model.armature``, zero unless set. The trial's
command is applied as generalised forces (``qfrc_applied``), held over each step of MuJoCo's
RK4 integrator with ``opt.timestep = dt``. The controller keeps the Pinocchio nominal model.

Needs the optional extra ``replearn[mujoco]`` (``pip install mujoco``).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from replearn.errors import ReplearnError, optional_import
from replearn.model.robot import Robot
from replearn.plants.rigid import RigidPlant


def mujoco_urdf(robot: Robot) -> str:
    """The robot's URDF as MuJoCo is given it: no visuals or collisions, locked joints fixed."""
    if not robot.source or not Path(robot.source).is_file():
        raise ReplearnError(
            f"the MuJoCo plant reads the robot's URDF again, but {robot.name} has no file "
            f"({robot.source!r}); load it from a URDF."
        )
    tree = ET.parse(robot.source)
    root = tree.getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    locked: dict[str, float] = {}
    if robot.locked is not None:
        names, q_full = robot.locked
        full = pin.buildModelFromUrdf(robot.source)
        for name in names:
            if full.existJointName(name):
                j = full.joints[full.getJointId(name)]
                locked[name] = float(q_full[j.idx_q]) if j.nq == 1 else 0.0
    for joint in root.iter("joint"):
        name = joint.get("name", "")
        if name in locked:
            _fix(joint, locked[name])
        mimic = joint.find("mimic")
        if mimic is not None:
            joint.remove(mimic)
    for el in root.findall("mujoco"):
        root.remove(el)
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(ext, "compiler", {"discardvisual": "true", "balanceinertia": "false"})
    return ET.tostring(root, encoding="unicode")


def _fix(joint: ET.Element, value: float) -> None:
    """Make a revolute or prismatic joint fixed at ``value`` (its origin moved by it)."""
    kind = joint.get("type")
    axis_el = joint.find("axis")
    axis = np.array([1.0, 0.0, 0.0]) if axis_el is None else np.array(
        [float(x) for x in axis_el.get("xyz", "1 0 0").split()]
    )  # fmt: skip
    joint.set("type", "fixed")
    for tag in ("limit", "dynamics", "axis", "calibration", "safety_controller"):
        for el in joint.findall(tag):
            joint.remove(el)
    if value == 0.0:
        return
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    xyz = np.array([float(x) for x in origin.get("xyz", "0 0 0").split()])
    rpy = np.array([float(x) for x in origin.get("rpy", "0 0 0").split()])
    R = pin.rpy.rpyToMatrix(*rpy)
    if kind == "prismatic":
        xyz = xyz + R @ axis * value
    elif kind in ("revolute", "continuous"):
        R = R @ pin.AngleAxis(value, axis / np.linalg.norm(axis)).matrix()
        rpy = pin.rpy.matrixToRpy(R)
    origin.set("xyz", " ".join(f"{x:.17g}" for x in xyz))
    origin.set("rpy", " ".join(f"{x:.17g}" for x in rpy))


class MujocoPlant(RigidPlant):
    """A rigid robot driven by joint torques, integrated by MuJoCo (RK4, the command held).

    It is a RigidPlant to the laws (they drive a rigid robot); its state is (q, q') in the
    robot's joint order, and :meth:`advance` steps MuJoCo instead of our integrator.
    """

    kind = "rigid"

    def __init__(self, robot: Robot, armature: np.ndarray | None = None) -> None:
        mujoco = optional_import("mujoco", "mujoco", "--plant mujoco")
        super().__init__(robot)
        if robot.model.nq != robot.dof:
            raise ReplearnError(
                f"{robot.name}: a continuous joint (stored as cos, sin) is not mapped to "
                "MuJoCo here; use the Pinocchio plant."
            )
        self._mj = mujoco
        self.xml = mujoco_urdf(robot)
        try:
            self.mj_model = mujoco.MjModel.from_xml_string(self.xml)
        except ValueError as exc:
            raise ReplearnError(f"MuJoCo could not load {robot.source}: {exc}") from None
        self.mj_model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        self.mj_data = mujoco.MjData(self.mj_model)
        ids = []
        for name in robot.joint_names:
            jid = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ReplearnError(f"MuJoCo's model of {robot.name} has no joint '{name}'.")
            ids.append(jid)
        if self.mj_model.nv != robot.dof:
            raise ReplearnError(
                f"MuJoCo's model of {robot.name} has {self.mj_model.nv} dof, replearn's "
                f"{robot.dof}; lock the same joints."
            )
        self._qadr = np.array([self.mj_model.jnt_qposadr[j] for j in ids])
        self._vadr = np.array([self.mj_model.jnt_dofadr[j] for j in ids])
        arm = robot.model.armature if armature is None else armature
        self.mj_model.dof_armature[self._vadr] = np.asarray(arm, float)
        self.armature = np.asarray(arm, float)

    @property
    def simulates(self) -> str:
        """What MuJoCo simulates beyond the rigid model, in one phrase (the run's header)."""
        parts = []
        for what, values, unit in (
            ("viscous damping", self.mj_model.dof_damping[self._vadr], "N m s/rad"),
            ("dry friction", self.mj_model.dof_frictionloss[self._vadr], "N m"),
            ("armature", self.mj_model.dof_armature[self._vadr], "kg m^2"),
        ):
            on = np.asarray(values) > 0
            if on.any():
                parts.append(
                    f"{what} on {int(on.sum())} joint(s) ({values[on].min():.3g}-"
                    f"{values[on].max():.3g} {unit})"
                )
        found = ", ".join(parts) if parts else "nothing the rigid model lacks"
        return f"MuJoCo's RK4 of the URDF, with its <dynamics>: {found}"

    def initial_state(
        self, q0: np.ndarray, v0: np.ndarray, a0: np.ndarray | None = None
    ) -> np.ndarray:
        """MuJoCo's data reset (warm starts too), then X = (q0, v0)."""
        self._mj.mj_resetData(self.mj_model, self.mj_data)
        self.mj_data.qpos[self._qadr] = q0
        self.mj_data.qvel[self._vadr] = v0
        return np.concatenate([q0, v0]).astype(float)

    def advance(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """One MuJoCo step of ``dt`` from x under u held constant."""
        n, m, d = self._n, self.mj_model, self.mj_data
        if m.opt.timestep != dt:
            m.opt.timestep = dt
        d.qpos[self._qadr] = x[:n]
        d.qvel[self._vadr] = x[n:]
        d.qfrc_applied[self._vadr] = u
        self._mj.mj_step(m, d)
        return np.concatenate([d.qpos[self._qadr], d.qvel[self._vadr]])

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(q', q'') by MuJoCo's forward dynamics (for checks; trials use :meth:`advance`)."""
        n, m, d = self._n, self.mj_model, self.mj_data
        d.qpos[self._qadr] = x[:n]
        d.qvel[self._vadr] = x[n:]
        d.qfrc_applied[self._vadr] = u
        self._mj.mj_forward(m, d)
        return np.concatenate([x[n:], d.qacc[self._vadr]])

    def with_robot(self, robot: Robot) -> MujocoPlant:
        """MuJoCo reads the URDF: another robot is another file."""
        if robot.source == self.robot.source and robot.name == self.robot.name:
            return MujocoPlant(robot, self.armature)
        raise ReplearnError(
            "the MuJoCo plant simulates the URDF as it is: payloads and payload variation "
            "are the Pinocchio plant's (drop --payload/--payload-variation or --plant mujoco)."
        )
