"""Planar n-link arms of uniform rods: the thesis's arms, written as URDF files.

The arm moves in a vertical plane. Its base is turned so that the arm's own x-y plane is
the world's x-z plane: angles are measured from the horizontal and gravity acts along the
arm's -y, as in the thesis's closed form (8.9)/(9.17). Link i is a slender rod of mass m_i
and length l_i along its x axis: centre of mass at l_i/2, inertia m_i l_i^2 / 12 about its
centre (the axial moment is that of a 2 cm radius rod, which no planar motion feels).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from replearn.errors import ReplearnError
from replearn.model.robot import Robot

ROD_RADIUS = 0.02  # m, for the axial moment and the drawing only


@dataclass(frozen=True)
class ArmSpec:
    """A planar arm of uniform rods: masses (kg), lengths (m), and where its numbers come from."""

    masses: tuple[float, ...]
    lengths: tuple[float, ...]
    note: str


#: The thesis arms shipped in replearn/robots/. What the thesis leaves out is our choice, said
#: in `note`.
THESIS_ARMS: dict[str, ArmSpec] = {
    "two_link_ch4": ArmSpec(
        (2.5, 2.0), (0.5, 0.5), "ch. 4.4: m1 = 2.5, m2 = 2 kg; l = 0.5 m is our choice"
    ),
    "two_link_ch5": ArmSpec(
        (2.0, 2.5),
        (0.6, 0.6),
        "ch. 5.4: masses and L not given; we use the ch. 8 arm (2, 2.5 kg, 0.6 m)",
    ),
    "two_link_ch8": ArmSpec((2.0, 2.5), (0.6, 0.6), "ch. 8.4 / 9.4 true arm"),
    "two_link_ch8_nominal": ArmSpec((1.7, 3.1), (0.8, 0.8), "ch. 8.4 model the controller knows"),
    "two_link_ch9_nominal": ArmSpec((1.7, 2.0), (0.6, 0.6), "ch. 9.4 model the controller knows"),
    "two_link_ch10": ArmSpec(
        (2.0, 2.5), (0.6, 0.6), "ch. 10.4 links; lengths not given, 0.6 m as ch. 8 (ours)"
    ),
    "two_link_ch10_nominal": ArmSpec(
        (2.0, 3.0), (0.6, 0.6), "ch. 10.4 model the controller knows (m2 = 3.0)"
    ),
    # I = m l^2 / 3 = 0.031 kg m^2 and MgL = m g l / 2 = 0.8 N m give l and m.
    "one_link_ch6": ArmSpec(
        (2 * 0.8 / (9.81 * (3 * 0.031 * 9.81 / 1.6)),),
        (3 * 0.031 * 9.81 / 1.6,),
        "ch. 6.4 link: I = 0.031 kg m^2, MgL = 0.8 N m as a uniform rod",
    ),
}


def planar_arm_urdf(
    masses: Sequence[float],
    lengths: Sequence[float],
    name: str = "planar_arm",
    effort: float = 500.0,
    velocity: float = 20.0,
) -> str:
    """URDF text of a planar arm of uniform rods, revolute joints about z.

    Args:
        masses: kg per link, each > 0.
        lengths: m per link, each > 0, as many as masses.
        name: the robot's name in the file.
        effort: torque limit per joint, N m (large: the thesis arms have none).
        velocity: speed limit per joint, rad/s.
    """
    masses = [float(m) for m in masses]
    lengths = [float(v) for v in lengths]
    if len(masses) != len(lengths) or not masses:
        raise ReplearnError(
            f"a planar arm needs one mass and one length per link; got {len(masses)} masses "
            f"and {len(lengths)} lengths."
        )
    if min(masses) <= 0 or min(lengths) <= 0:
        raise ReplearnError(f"masses and lengths must be > 0; got {masses}, {lengths}.")
    grey = ("grey", np.array([0.6, 0.6, 0.65, 1]))
    orange = ("orange", np.array([0.95, 0.55, 0.1, 1]))
    robot = etree.Element("robot", name=name)
    links = [etree.SubElement(robot, "link", name="base")]
    _visual(links[0], ("sphere", {"radius": 0.05}), np.eye(4), grey)
    joints = []
    parent = "base"
    for i, (m, length) in enumerate(zip(masses, lengths, strict=True), start=1):
        com = _translation(length / 2, 0, 0)
        inertia = np.diag([m * ROD_RADIUS**2 / 2, m * length**2 / 12, m * length**2 / 12])
        rod = com @ _rpy(0, np.pi / 2, 0)  # URDF cylinders lie along z
        link = etree.SubElement(robot, "link", name=f"link{i}")
        inertial = etree.SubElement(link, "inertial")
        _origin(inertial, com)
        etree.SubElement(inertial, "mass", value=str(m))
        terms = {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2)}
        terms["izz"] = (2, 2)
        etree.SubElement(inertial, "inertia", {t: str(inertia[ij]) for t, ij in terms.items()})
        _visual(link, ("cylinder", {"radius": ROD_RADIUS, "length": length}), rod, orange)
        _visual(link, ("sphere", {"radius": 1.5 * ROD_RADIUS}), np.eye(4), grey)
        # Joint 1 turns the arm's plane upright: arm y = world z, so gravity is along arm -y.
        origin = _rpy(np.pi / 2, 0, 0) if i == 1 else _translation(lengths[i - 2], 0, 0)
        joint = _joint(f"joint{i}", "revolute", parent, f"link{i}", origin)
        etree.SubElement(joint, "axis", xyz=" ".join(map(str, np.array([0.0, 0.0, 1.0]))))
        limit = {"effort": effort, "velocity": velocity, "lower": -50.0, "upper": 50.0}
        etree.SubElement(joint, "limit", {k: str(v) for k, v in limit.items()})
        joints.append(joint)
        parent = f"link{i}"
    tip = etree.SubElement(robot, "link", name="tip")
    _visual(tip, ("sphere", {"radius": 1.5 * ROD_RADIUS}), np.eye(4), grey)
    joints.append(_joint("tip_joint", "fixed", parent, "tip", _translation(lengths[-1], 0, 0)))
    robot.extend(joints)
    for material in (grey, orange):
        _material(robot, material)
    text = etree.tostring(robot, pretty_print=True, encoding="unicode")
    made = f"<!-- {name}: made by replearn.model.planar_arm -->"
    head = f"<?xml version='1.0' encoding='utf-8'?>\n{made}"
    return f"{head}\n{text}"


def planar_arm(
    masses: Sequence[float], lengths: Sequence[float], name: str = "planar_arm"
) -> Robot:
    """A planar arm of uniform rods as a Robot, without writing a file (e.g. a nominal model)."""
    from replearn.model.loading import robot_from_model
    from replearn.model.urdf_check import check_urdf, read_urdf

    xml = planar_arm_urdf(masses, lengths, name)
    check_urdf(read_urdf(xml, name), name)
    return robot_from_model(pin.buildModelFromXML(xml), name, source=None, ee_frame="tip")


def write_thesis_arms(directory: str | Path) -> list[Path]:
    """Write every arm of :data:`THESIS_ARMS` as ``<name>.urdf`` into ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, spec in THESIS_ARMS.items():
        path = directory / f"{name}.urdf"
        path.write_text(planar_arm_urdf(spec.masses, spec.lengths, name))
        paths.append(path)
    return paths


def _translation(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = pin.rpy.rpyToMatrix(roll, pitch, yaw)
    return T


def _joint(name: str, kind: str, parent: str, child: str, origin: np.ndarray) -> etree._Element:
    joint = etree.Element("joint", name=name, type=kind)
    etree.SubElement(joint, "parent", link=parent)
    etree.SubElement(joint, "child", link=child)
    _origin(joint, origin)
    return joint


def _visual(
    link: etree._Element,
    shape: tuple[str, dict[str, float]],
    origin: np.ndarray,
    material: tuple[str, np.ndarray],
) -> None:
    """A ``<visual>`` of ``shape`` (its tag and sizes, m) at ``origin`` in ``material``."""
    visual = etree.SubElement(link, "visual")
    geometry = etree.SubElement(visual, "geometry")
    etree.SubElement(geometry, shape[0], {k: str(v) for k, v in shape[1].items()})
    _origin(visual, origin)
    _material(visual, material)


def _material(parent: etree._Element, material: tuple[str, np.ndarray]) -> None:
    name, rgba = material
    element = etree.SubElement(parent, "material", name=name)
    etree.SubElement(element, "color", rgba=" ".join(map(str, rgba)))


def _origin(parent: etree._Element, T: np.ndarray) -> None:
    """``<origin xyz rpy>`` of the 4x4 transform ``T``: roll, pitch, yaw with R = Rz Ry Rx."""
    M = T[:3, :3]
    cy = np.sqrt(M[0, 0] * M[0, 0] + M[1, 0] * M[1, 0])
    if cy > 4.0 * np.finfo(float).eps:
        rpy = (np.arctan2(M[2, 1], M[2, 2]), np.arctan2(-M[2, 0], cy), np.arctan2(M[1, 0], M[0, 0]))
    else:  # pitch of +-pi/2: roll and yaw turn about the same axis, yaw taken as 0
        rpy = (np.arctan2(-M[1, 2], M[1, 1]), np.arctan2(-M[2, 0], cy), 0.0)
    xyz = " ".join(map(str, T[:3, 3]))
    etree.SubElement(parent, "origin", xyz=xyz, rpy=" ".join(map(str, rpy)))


if __name__ == "__main__":  # python -m replearn.model.planar_arm [folder, default replearn/robots/]
    import sys

    from replearn.model.loading import ROBOTS_DIR

    for written in write_thesis_arms(sys.argv[1] if len(sys.argv) > 1 else ROBOTS_DIR):
        print(written)
