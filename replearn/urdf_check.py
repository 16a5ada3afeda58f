"""Check a URDF as a document before Pinocchio sees it, with errors a user can act on.

Pinocchio accepts files it cannot simulate (negative masses, impossible inertias) and its
parse errors rarely name the element at fault. yourdfpy reads the file as a document; here
we check what a simulation needs and say what to change.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import yourdfpy
from lxml import etree

from replearn.errors import ReplearnError

MOVING_JOINT_TYPES = ("revolute", "continuous", "prismatic")


def read_urdf(source: str | Path, label: str) -> yourdfpy.URDF:
    """Parse a URDF file (a path) or document (a string holding XML) without loading meshes.

    Args:
        source: path to a ``.urdf`` file, or the XML text itself.
        label: how to name the source in error messages (usually the path).

    Raises:
        ReplearnError: the file does not exist or is not a valid URDF.
    """
    text = str(source)
    is_xml = text.lstrip().startswith("<")
    if not is_xml and not Path(text).is_file():
        raise ReplearnError(
            f"{label}: no such file. Give the path to a .urdf file, the name of a robot in "
            "replearn/robots/, or an example-robot-data name (`replearn robots` lists them)."
        )
    data = text.encode() if is_xml else Path(text).read_bytes()
    _check_xml(data, label)
    try:
        return yourdfpy.URDF.load(
            io.BytesIO(data),
            build_scene_graph=False,
            load_meshes=False,
            build_collision_scene_graph=False,
            load_collision_meshes=False,
        )
    except Exception as exc:  # yourdfpy raises lxml, KeyError and its own errors alike
        raise ReplearnError(
            f"{label}: not a valid URDF ({type(exc).__name__}: {exc}). Check that the file is "
            "well-formed XML with a <robot> root, and that every joint names existing links."
        ) from exc


def _check_xml(data: bytes, label: str) -> None:
    """Refuse a document that is not well-formed XML with a <robot> root.

    yourdfpy silently recovers from broken XML (a truncated file reads as a robot with fewer
    links), so the document is parsed strictly first. Undeclared namespace prefixes (xacro
    leftovers) are the one slip let through: Pinocchio's parser ignores them too.
    """
    parser = etree.XMLParser(recover=True)
    root = etree.fromstring(data, parser=parser) if data.strip() else None
    errors = [
        e
        for e in parser.error_log
        if e.domain_name != "NAMESPACE" and e.level >= etree.ErrorLevels.ERROR
    ]
    if errors or root is None:
        where = f"line {errors[0].line}: {errors[0].message}" if errors else "the file is empty"
        raise ReplearnError(
            f"{label}: not well-formed XML ({where}). Fix the XML there (a URDF is an XML "
            "document with a <robot> root)."
        )
    if etree.QName(root).localname != "robot":
        raise ReplearnError(
            f"{label}: the root element is <{etree.QName(root).localname}>, not <robot>: this "
            "is not a URDF. Give a URDF file (an XML document with a <robot> root)."
        )


def check_urdf(urdf: yourdfpy.URDF, label: str) -> None:
    """Refuse masses and inertias that no physical body has, and robots that cannot move.

    A link may have no ``<inertial>`` (massless links between joints are normal); a link
    that has one must have mass >= 0 and an inertia tensor that is positive semi-definite and
    satisfies the triangle inequalities (each principal moment at most the sum of the other
    two).

    Raises:
        ReplearnError: naming the link or the robot and what to change.
    """
    robot = urdf.robot
    for link in robot.links:
        inertial = link.inertial
        if inertial is None:
            continue
        mass = inertial.mass if inertial.mass is not None else 0.0
        if not np.isfinite(mass) or mass < 0.0:
            raise ReplearnError(
                f"{label}: link '{link.name}' has mass {mass} kg; a mass must be finite and "
                ">= 0. Fix the <mass value=...> of that link."
            )
        if inertial.inertia is None:
            continue
        inertia = np.asarray(inertial.inertia, dtype=float)
        if not np.all(np.isfinite(inertia)):
            raise ReplearnError(f"{label}: link '{link.name}' has a non-finite inertia.")
        moments = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
        scale = max(float(np.max(np.abs(moments))), 1e-12)
        if moments[0] < -1e-9 * scale:
            raise ReplearnError(
                f"{label}: link '{link.name}' has an inertia with a negative principal moment "
                f"({moments[0]:.3g} kg m^2); no body has one. Fix its <inertia ixx=... izz=...>."
            )
        a, b, c = moments
        if c > a + b + 1e-9 * scale:
            raise ReplearnError(
                f"{label}: link '{link.name}' has principal moments {a:.3g}, {b:.3g}, {c:.3g} "
                "kg m^2 that break the triangle inequality (the largest exceeds the sum of the "
                "other two), which no body can have. Fix its <inertia>."
            )
    links = {link.name for link in robot.links}
    for joint in robot.joints:
        for role, name in (("parent", joint.parent), ("child", joint.child)):
            if name not in links:
                raise ReplearnError(
                    f"{label}: joint '{joint.name}' has {role} link '{name}', which the file "
                    "does not define. Add a <link name=...> of that name or fix the joint's "
                    f"<{role} link=...>."
                )
    if not any(j.type in MOVING_JOINT_TYPES for j in robot.joints):
        raise ReplearnError(
            f"{label}: the robot has no moving joint (only fixed or floating ones), so there "
            "is nothing to control. Make the joints that should move revolute, continuous or "
            "prismatic (<joint type=...>)."
        )
