"""How a real robot differs from its URDF: perturbed bodies, tools added or missing, armature.

Each function returns a new :class:`~replearn.model.robot.Robot` (the one given is not
changed). They make the *true* robot of a run; the controller's model keeps the URDF
(:meth:`Robot.nominal`). Every body they leave is physically consistent: its pseudo-inertia

    J = [[Sigma, m c], [m c^T, m]],  Sigma = integral of rho r r^T dV (about the joint frame)

is positive semi-definite, which is the same as m >= 0 and principal moments of inertia
about the centre of mass that obey the triangle inequality (Wensing, Kim, Slotine, "Linear
matrix inequalities for physically consistent inertial parameter identification", 2017).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from replearn.errors import ReplearnError
from replearn.model.robot import Robot, _find_frame

#: the radius of the solid sphere a tool is when its inertia is not given (as ``--payload``), m.
TOOL_RADIUS = 0.03


def pseudo_inertia(body: pin.Inertia) -> np.ndarray:
    """The 4x4 pseudo-inertia J of a body (kg, kg m, kg m^2), Pinocchio's layout."""
    return np.array(body.toPseudoInertia().toMatrix())


def from_pseudo_inertia(J: np.ndarray) -> pin.Inertia:
    """The body of a 4x4 pseudo-inertia (symmetrised); a massless J gives a zero body."""
    J = 0.5 * (J + J.T)
    if J[3, 3] <= 0.0:
        return pin.Inertia.Zero()
    return pin.Inertia.FromPseudoInertia(pin.PseudoInertia.FromMatrix(J))


def consistency_margin(body: pin.Inertia) -> float:
    """Smallest eigenvalue of the body's pseudo-inertia over its largest (>= 0: physical)."""
    eig = np.linalg.eigvalsh(pseudo_inertia(body))
    return float(eig[0] / max(abs(eig[-1]), 1e-300))


def perturbed(robot: Robot, fraction: float, seed: int = 0) -> Robot:
    """The robot with every body's mass, centre of mass and inertia changed at random.

    Body i's pseudo-inertia J_i becomes J_i' = S (I + fraction E) S with S = J_i^(1/2) and
    E a random symmetric matrix with eigenvalues uniform in [-1, 1] (a random rotation of
    them). So (1 - fraction) J_i <= J_i' <= (1 + fraction) J_i: J_i' stays positive
    (physical), and every quadratic form of the body's mass distribution -- its mass, its
    moment of inertia about any axis, its kinetic energy in any motion -- changes by at most
    +-fraction. The mass matrix follows: (1 - f) M(q) <= M'(q) <= (1 + f) M(q) at every q
    (armature aside). Mass, centre and inertia change together, not each on its own scale.

    Args:
        robot: the robot (its URDF bodies).
        fraction: in [0, 1); 0.3 for up to +-30 %.
        seed: the same seed gives the same robot.
    """
    if not 0.0 <= fraction < 1.0:
        raise ReplearnError(f"perturb is a fraction in [0, 1) (0.3 for 30 %); got {fraction}.")
    model = pin.Model(robot.model)
    if fraction == 0.0:
        return robot.copy_with(model, robot.name)
    rng = np.random.default_rng([int(seed), 0x7E57])
    for j in range(1, model.njoints):
        J = pseudo_inertia(model.inertias[j])
        w, V = np.linalg.eigh(J)
        S = (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T
        Q, R = np.linalg.qr(rng.standard_normal((4, 4)))
        Q = Q * np.sign(np.diag(R))  # a uniformly random rotation
        E = (Q * rng.uniform(-1.0, 1.0, 4)) @ Q.T
        model.inertias[j] = from_pseudo_inertia(S @ (np.eye(4) + fraction * E) @ S)
    return robot.copy_with(model, f"{robot.name} (perturbed {fraction:g}, seed {seed})")


@dataclass(frozen=True)
class Tool:
    """A rigid tool fixed to a frame of the robot.

    Attributes:
        mass: kg (> 0).
        centre: its centre of mass in the frame, m.
        inertia: its 3x3 inertia about its centre of mass, frame axes, kg m^2 (None: a solid
            sphere of :data:`TOOL_RADIUS`, as ``--payload``).
        frame: the frame it is fixed to (None: the end effector).
    """

    mass: float
    centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[tuple[float, ...], ...] | None = None
    frame: str | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass) and self.mass > 0):
            raise ReplearnError(f"a tool's mass is a finite number of kg > 0; got {self.mass}.")
        if len(self.centre) != 3 or not all(math.isfinite(c) for c in self.centre):
            raise ReplearnError(f"a tool's centre is 3 finite numbers, m; got {self.centre}.")
        if self.inertia is not None:
            rot = np.asarray(self.inertia, float)
            if rot.shape != (3, 3) or not np.all(np.isfinite(rot)) or not np.allclose(rot, rot.T):
                raise ReplearnError(f"a tool's inertia is a symmetric 3x3 matrix; got {rot}.")
            moments = np.linalg.eigvalsh(rot)
            if moments[0] < 0 or moments[2] > moments[0] + moments[1] + 1e-12 * moments[2]:
                raise ReplearnError(
                    f"a tool's principal moments {np.round(moments, 9).tolist()} kg m^2 are not "
                    "a body's (each >= 0, none above the sum of the other two)."
                )

    def body(self) -> pin.Inertia:
        """Its inertia in the frame (Pinocchio's: mass, centre, inertia about the centre)."""
        if self.inertia is None:
            sphere = pin.Inertia.FromSphere(self.mass, TOOL_RADIUS)
            rotational = sphere.inertia
        else:
            rotational = np.asarray(self.inertia, float)
        return pin.Inertia(self.mass, np.asarray(self.centre, float), rotational)


def with_tool(robot: Robot, tool: Tool) -> Robot:
    """The robot carrying ``tool`` (added to the body of the frame's joint).

    Raises:
        ReplearnError: the frame does not exist.
    """
    frame_name = tool.frame or robot.ee_frame
    if not robot.model.existFrame(frame_name):
        names = ", ".join(f.name for f in robot.model.frames)
        raise ReplearnError(f"tool: {robot.name} has no frame '{frame_name}'; frames: {names}.")
    model = pin.Model(robot.model)
    frame = model.frames[_find_frame(model, frame_name)]
    model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + frame.placement.act(
        tool.body()
    )
    return robot.copy_with(model, f"{robot.name}+tool {tool.mass:g}kg")


def _subtree_links(urdf: str, link: str) -> tuple[list[str], list[str]]:
    """(the link and every link below it, the joints that carry them) in a URDF file."""
    root = ET.parse(urdf).getroot()
    children: dict[str, list[tuple[str, str]]] = {}
    for joint in root.iter("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is not None and child is not None:
            children.setdefault(parent.get("link", ""), []).append(
                (joint.get("name", ""), child.get("link", ""))
            )
    names = {str(ln.get("name")) for ln in root.iter("link")}
    if link not in names:
        raise ReplearnError(
            f"remove_tool: the URDF has no link '{link}'; links: {', '.join(sorted(names))}."
        )
    into = {below: name for kids in children.values() for name, below in kids}
    links: list[str] = []
    joints, todo = [into.get(link, "")], [link]
    while todo:
        current = todo.pop()
        links.append(current)
        for joint_name, below in children.get(current, []):
            joints.append(joint_name)
            todo.append(below)
    return links, [j for j in joints if j]


def without_subtree(robot: Robot, link: str) -> tuple[Robot, float]:
    """The robot without ``link`` and all the links below it (a tool its URDF has).

    The links must hang from the rest by fixed (or locked) joints: their inertia is then
    part of a moving joint's body (Pinocchio keeps each such link's inertia on its frame),
    and is subtracted from that body exactly.

    Returns:
        (the robot, the mass removed in kg).

    Raises:
        ReplearnError: no URDF, no such link, a moving joint in the subtree, or a body left
            impossible.
    """
    if robot.source is None or not Path(robot.source).is_file():
        raise ReplearnError(
            f"remove_tool needs the robot's URDF to find the links below '{link}'; "
            f"{robot.name} has none."
        )
    links, joints = _subtree_links(robot.source, link)
    model = pin.Model(robot.model)
    moving = [j for j in joints if model.existJointName(j)]
    if moving:
        raise ReplearnError(
            f"remove_tool: '{link}' is moved by the joint(s) {', '.join(moving)}; only links "
            "fixed to the arm (or locked, like a gripper's fingers) can be removed."
        )
    removed: dict[int, pin.Inertia] = {}
    for name in links:
        body = [f for f in model.frames if f.name == name and f.type == pin.FrameType.BODY]
        if not body:
            continue
        holder = model.frames[body[0].parentFrame]  # the (fixed) joint frame with its inertia
        piece = holder.placement.act(holder.inertia)
        joint = holder.parentJoint
        if joint == 0:
            continue  # fixed to the world: no part of the dynamics
        removed[joint] = removed.get(joint, pin.Inertia.Zero()) + piece
    mass = 0.0
    for joint, piece in removed.items():
        left = pseudo_inertia(model.inertias[joint]) - pseudo_inertia(piece)
        eig = np.linalg.eigvalsh(left)
        if left[3, 3] <= 0 or eig[0] < -1e-9 * max(eig[-1], 1e-12):
            raise ReplearnError(
                f"remove_tool: taking '{link}' ({piece.mass:g} kg) off {model.names[joint]}'s "
                "body leaves it impossible; its URDF inertia does not hold that link."
            )
        model.inertias[joint] = from_pseudo_inertia(left)
        mass += piece.mass
    if mass == 0.0:
        raise ReplearnError(f"remove_tool: '{link}' and the links below it have no mass.")
    return robot.copy_with(model, f"{robot.name}-{link}"), mass


def with_armature(robot: Robot, armature: float | Sequence[float]) -> Robot:
    """The robot with rotor inertia (kg m^2) reflected to each joint: M(q) + diag(armature).

    Pinocchio's ``model.armature`` (its ABA and CRBA add it to the diagonal of M).
    """
    given = np.asarray(armature, float).ravel()
    if given.size not in (1, robot.dof):
        raise ReplearnError(
            f"armature takes one value or one per joint ({robot.dof}); got {given.size}."
        )
    values = np.broadcast_to(given, (robot.dof,)).copy()
    if not np.all(np.isfinite(values)) or np.any(values < 0):
        raise ReplearnError(f"armature must be finite and >= 0 kg m^2; got {values.tolist()}.")
    model = pin.Model(robot.model)
    model.armature = model.armature + values
    return robot.copy_with(model, robot.name)
