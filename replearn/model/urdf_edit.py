"""A URDF rewritten with other inertial parameters and joint friction (``replearn identify``).

The dynamics see one body per moving joint: the joint's child link and every link fixed to
it (and the links of joints that loading locked, a gripper's). A body of ``new`` is written
into the child link's ``<inertial>`` (in the link's frame, which is the joint's); links fixed
to it lose their ``<inertial>`` (their mass is in the child's now, said in a comment); links
of locked joints keep theirs (at the neutral posture the written file loads in), and the
child gets the body less them. Each moving joint gets
``<dynamics damping friction>``. Relative mesh paths are made absolute, so that the file can
live elsewhere. Everything else of the file is kept as it is.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from replearn.errors import ReplearnError
from replearn.model.robot import Robot
from replearn.model.urdf_check import _body_inertia, build_model, read_urdf


def _fmt(x: float) -> str:
    return repr(float(x))


def _physical(body: pin.Inertia) -> bool:
    moments = np.linalg.eigvalsh(body.inertia)
    size = max(float(moments[-1]), 1e-12)
    a, b, c = moments
    return body.mass > 0.0 and a >= -1e-9 * size and c <= a + b + 1e-9 * size


def locked_parts(source: str | Path, prior: Robot) -> np.ndarray:
    """Per body of ``prior``, the inertial parameters of its links of locked joints (10 each).

    What the file keeps of each body when it is rewritten (:func:`rewritten_urdf`), at the
    neutral posture the written file loads in (a URDF has no SRDF); zeros where none.
    """
    path = Path(source)
    return np.concatenate([part.toDynamicParameters() for part in _locked(path, prior)])


def _locked(path: Path, prior: Robot) -> list[pin.Inertia]:
    from replearn.model.loading import load_robot

    label = str(path)
    urdf = read_urdf(path, label)
    full = build_model(path, label)
    names_locked = prior.locked[0] if prior.locked is not None else ()
    as_loaded = load_robot(path, lock=names_locked, lock_gripper=False)
    parts = []
    for k, name in enumerate(prior.joint_names, start=1):
        if not full.existJointName(name):
            raise ReplearnError(f"{label}: no joint '{name}' to write the identified body into.")
        merged, _ = _body_inertia(urdf, full, full.getJointId(name))
        part = as_loaded.model.inertias[k] - merged
        parts.append(part if part.mass > 1e-12 else pin.Inertia.Zero())
    return parts


def rewritten_urdf(
    source: str | Path,
    prior: Robot,
    new: Robot,
    damping: np.ndarray,
    friction: np.ndarray,
    note: str,
) -> str:
    """The text of ``source`` with ``new``'s bodies and the joint friction written in.

    Args:
        source: the URDF that ``prior`` was loaded from.
        prior: the robot as loaded from it (its locked joints say which links to keep).
        new: the same robot with other inertial parameters.
        damping: viscous friction per moving joint of ``prior``, N m s/rad.
        friction: Coulomb friction per moving joint, N m.
        note: a comment put at the top of the file.

    Raises:
        ReplearnError: a body of ``new`` less the links of locked joints on it
            (:func:`locked_parts`) is no body.
    """
    path = Path(source)
    label = str(path)
    urdf = read_urdf(path, label)
    full = build_model(path, label)
    locked_links = _locked(path, prior)
    tree = etree.parse(str(path), etree.XMLParser(remove_blank_text=True))
    root = tree.getroot()
    links = {el.get("name"): el for el in root if el.tag == "link"}
    joints = {el.get("name"): el for el in root if el.tag == "joint"}
    for k, name in enumerate(prior.joint_names, start=1):
        if name not in joints:
            raise ReplearnError(f"{label}: no joint '{name}' to write the identified body into.")
        _, names = _body_inertia(urdf, full, full.getJointId(name))
        locked = locked_links[k - 1]
        child = new.model.inertias[k] - locked if locked.mass > 0.0 else new.model.inertias[k]
        child_name = joints[name].find("child").get("link")
        if not _physical(child):
            raise ReplearnError(
                f"{label}: the identified body of joint '{name}' ({new.model.inertias[k].mass:.4g}"
                f" kg) less the links of locked joints on it ({locked.mass:.4g} kg) is no body; "
                "identify with those joints unlocked or removed from the URDF."
            )
        _write_inertial(links[child_name], child)
        for other in names:
            if other != child_name and links[other].find("inertial") is not None:
                links[other].remove(links[other].find("inertial"))
                links[other].insert(0, etree.Comment(f" inertial merged into {child_name} "))
        _write_dynamics(joints[name], damping[k - 1], friction[k - 1])
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename", "")
        if filename and "://" not in filename and not Path(filename).is_absolute():
            mesh.set("filename", str((path.parent / filename).resolve()))
    root.insert(0, etree.Comment(f" {note} "))
    text = etree.tostring(root, pretty_print=True, encoding="unicode")
    return f"<?xml version='1.0' encoding='utf-8'?>\n{text}"


def _write_inertial(link: etree._Element, body: pin.Inertia) -> None:
    """``body`` (in the link's frame) as the link's ``<inertial>``, about its centre of mass."""
    old = link.find("inertial")
    inertial = etree.Element("inertial")
    if old is not None:
        link.replace(old, inertial)
    else:
        link.insert(0, inertial)
    c, I_c = body.lever, body.inertia
    etree.SubElement(inertial, "origin", xyz=" ".join(_fmt(x) for x in c), rpy="0 0 0")
    etree.SubElement(inertial, "mass", value=_fmt(body.mass))
    terms = {"ixx": I_c[0, 0], "ixy": I_c[0, 1], "ixz": I_c[0, 2]}
    terms.update({"iyy": I_c[1, 1], "iyz": I_c[1, 2], "izz": I_c[2, 2]})
    etree.SubElement(inertial, "inertia", {k: _fmt(v) for k, v in terms.items()})


def _write_dynamics(joint: etree._Element, damping: float, friction: float) -> None:
    dynamics = joint.find("dynamics")
    if dynamics is None:
        dynamics = etree.SubElement(joint, "dynamics")
    dynamics.set("damping", _fmt(damping))
    dynamics.set("friction", _fmt(friction))
