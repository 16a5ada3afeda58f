"""A URDF document read into small typed records: what replearn's checks need, no meshes.

The records hold each link's name, inertial and visuals and each joint's name, type, links,
limits and mimic, read from the lxml tree :func:`replearn.model.urdf_check.read_urdf` has
already checked element by element. Every number of an element a URDF reader parses (the
geometry, origin and colour of a visual or collision, a mimic's multiplier, a safety
controller's gains) is refused with its line if it is no number.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from lxml import etree

from replearn.errors import ReplearnError

INERTIA_TERMS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
#: The shapes a URDF ``<geometry>`` holds.
GEOMETRIES = ("box", "cylinder", "sphere", "mesh")


@dataclass(frozen=True)
class Inertial:
    """A link's ``<inertial>``: mass, centre-of-mass frame and inertia.

    ``mass`` in kg; ``origin`` the centre-of-mass frame in the link's frame (a 4x4
    homogeneous transform, m); ``inertia`` the 3x3 inertia about the centre in that frame's
    axes (kg m^2).
    """

    mass: float
    origin: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class Link:
    """A ``<link>``: its name, inertial (None: massless) and each ``<visual>``'s shape.

    ``visuals`` holds "box", "cylinder", "sphere" or "mesh" per ``<visual>``, in file order.
    """

    name: str
    inertial: Inertial | None
    visuals: tuple[str, ...]


@dataclass(frozen=True)
class Limit:
    """A joint's ``<limit>``: positions (rad or m), effort (N m or N), velocity (rad/s or m/s).

    None where the file gives none.
    """

    lower: float | None
    upper: float | None
    effort: float | None
    velocity: float | None


@dataclass(frozen=True)
class Mimic:
    """A joint's ``<mimic>``: q = multiplier * q_joint + offset (None: no joint named)."""

    joint: str | None
    multiplier: float
    offset: float


@dataclass(frozen=True)
class Joint:
    """A ``<joint>``: its name, type, parent and child link, limit and mimic."""

    name: str
    type: str
    parent: str
    child: str
    limit: Limit | None
    mimic: Mimic | None


@dataclass(frozen=True)
class UrdfRobot:
    """A ``<robot>``: its name, links and joints in file order."""

    name: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]


@dataclass(frozen=True)
class Urdf:
    """A URDF document as read (its ``<robot>``; what a document adds later goes here)."""

    robot: UrdfRobot


def tag(element: etree._Element) -> str:
    """An element's name without its namespace ("" for a comment).

    An undeclared prefix (``xacro:property``, which lxml keeps when it recovers) stays in the
    name, so that such an element is no ``<link>`` or ``<joint>``.
    """
    name = element.tag
    if not isinstance(name, str):
        return ""
    return name.rsplit("}", 1)[-1]


def children(element: etree._Element, name: str) -> list[etree._Element]:
    """The child elements of ``element`` called ``name``, in file order."""
    return [c for c in element if tag(c) == name]


def _first(element: etree._Element, name: str) -> etree._Element | None:
    found = children(element, name)
    return found[0] if found else None


def _floats(
    element: etree._Element,
    attribute: str,
    default: str | None,
    where: str,
    label: str,
    count: int | None = None,
    commas: bool = False,
) -> list[float] | None:
    """The numbers of ``attribute`` (``default`` if absent, None if that is None too).

    Raises:
        ReplearnError: a part is no number, or there are not ``count`` of them.
    """
    value = element.get(attribute, default)
    if value is None:
        return None
    try:
        numbers = [float(p) for p in (value.replace(",", " ") if commas else value).split()]
    except ValueError:
        numbers = None
    if numbers is None or (count is not None and len(numbers) != count):
        what = "a number" if count == 1 else f"{count or ''} numbers separated by spaces".strip()
        raise ReplearnError(
            f"{label} line {element.sourceline}: {where} has <{tag(element)} "
            f'{attribute}="{value}">, which is not {what}. Write plain numbers with a decimal '
            "point (1.5, not 1,5)."
        )
    return numbers


def _number(element: etree._Element, attribute: str, where: str, label: str) -> float | None:
    numbers = _floats(element, attribute, None, where, label, count=1)
    return numbers[0] if numbers is not None else None


def _number_or(
    element: etree._Element, attribute: str, default: float, where: str, label: str
) -> float:
    number = _number(element, attribute, where, label)
    return number if number is not None else default


def _origin(element: etree._Element | None, where: str, label: str) -> np.ndarray:
    """The 4x4 transform of an ``<origin xyz rpy>`` (identity without one), m and rad."""
    T = np.eye(4)
    if element is None:
        return T
    xyz = _floats(element, "xyz", "0 0 0", where, label, count=3)
    rpy = _floats(element, "rpy", "0 0 0", where, label, count=3)
    assert xyz is not None and rpy is not None
    T[:3, :3] = pin.rpy.rpyToMatrix(*rpy)
    T[:3, 3] = xyz
    return T


def _check_material(material: etree._Element, where: str, label: str) -> None:
    for color in children(material, "color"):
        _floats(color, "rgba", None, where, label)


def _geometry(shape_of: etree._Element, where: str, label: str) -> str:
    """The shape of a ``<visual>`` or ``<collision>``, its numbers checked.

    Raises:
        ReplearnError: no ``<geometry>``, no known shape in it, or a size that is no number.
    """
    kind = tag(shape_of)
    origin = _first(shape_of, "origin")
    if origin is not None:
        _origin(origin, where, label)
    for material in children(shape_of, "material"):
        _check_material(material, where, label)
    geometry = _first(shape_of, "geometry")
    shapes = [c for c in geometry if tag(c)] if geometry is not None else []
    if geometry is None or not shapes or tag(shapes[0]) not in GEOMETRIES:
        has = f"<{tag(shapes[0])}>" if shapes else "nothing"
        inside = f"a <geometry> holding {has}" if geometry is not None else "no <geometry>"
        raise ReplearnError(
            f"{label} line {shape_of.sourceline}: {where} has a <{kind}> with {inside}; give "
            f"it a <geometry> with one of {', '.join(f'<{g}>' for g in GEOMETRIES)}."
        )
    shape = shapes[0]
    needs = {"box": ("size",), "cylinder": ("radius", "length"), "sphere": ("radius",)}
    for attribute in needs.get(tag(shape), ()):
        if shape.get(attribute) is None:
            raise ReplearnError(
                f"{label} line {shape.sourceline}: {where} has a <{tag(shape)}> without "
                f'{attribute}="..."; give it (in m).'
            )
        if attribute == "size":  # a box's size may be written with commas
            _floats(shape, "size", None, where, label, commas=True)
        else:
            _number(shape, attribute, where, label)
    if tag(shape) == "mesh":
        _floats(shape, "scale", None, where, label, commas=True)
    return tag(shape)


def _link(element: etree._Element, label: str) -> Link:
    name = element.get("name", "")
    where = f"link '{name}'"
    inertial = None
    found = _first(element, "inertial")
    if found is not None:
        mass, inertia = _first(found, "mass"), _first(found, "inertia")
        # read_urdf's element checks have refused an <inertial> without these.
        assert mass is not None and inertia is not None
        terms = {t: _number_or(inertia, t, 0.0, where, label) for t in INERTIA_TERMS}
        inertia_matrix = np.array(
            [
                [terms["ixx"], terms["ixy"], terms["ixz"]],
                [terms["ixy"], terms["iyy"], terms["iyz"]],
                [terms["ixz"], terms["iyz"], terms["izz"]],
            ],
            dtype=float,
        )
        inertial = Inertial(
            mass=_number_or(mass, "value", 0.0, where, label),
            origin=_origin(_first(found, "origin"), where, label),
            inertia=inertia_matrix,
        )
    visuals = tuple(_geometry(v, where, label) for v in children(element, "visual"))
    for collision in children(element, "collision"):
        _geometry(collision, where, label)
    return Link(name=name, inertial=inertial, visuals=visuals)


def _joint(element: etree._Element, label: str) -> Joint:
    name = element.get("name", "")
    where = f"joint '{name}'"
    parent, child = _first(element, "parent"), _first(element, "child")
    # read_urdf's element checks have refused a joint without these.
    assert parent is not None and child is not None
    found = _first(element, "limit")
    limit = (
        Limit(
            lower=_number(found, "lower", where, label),
            upper=_number(found, "upper", where, label),
            effort=_number(found, "effort", where, label),
            velocity=_number(found, "velocity", where, label),
        )
        if found is not None
        else None
    )
    found = _first(element, "mimic")
    mimic = (
        Mimic(
            joint=found.get("joint"),
            multiplier=_number_or(found, "multiplier", 1.0, where, label),
            offset=_number_or(found, "offset", 0.0, where, label),
        )
        if found is not None
        else None
    )
    for safety in children(element, "safety_controller"):
        for attribute in ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity"):
            _number(safety, attribute, where, label)
    for calibration in children(element, "calibration"):
        for attribute in ("rising", "falling"):
            _number(calibration, attribute, where, label)
    return Joint(
        name=name,
        type=element.get("type", ""),
        parent=parent.get("link", ""),
        child=child.get("link", ""),
        limit=limit,
        mimic=mimic,
    )


def parse_urdf(root: etree._Element, label: str) -> Urdf:
    """The records of a ``<robot>`` element whose links and joints have been checked.

    Raises:
        ReplearnError: the robot has no name, or a number of a visual, collision, material,
            mimic, safety controller or calibration is no number (with its line).
    """
    name = root.get("name")
    if name is None:
        raise ReplearnError(
            f'{label} line {root.sourceline}: the <robot> has no name. Give it name="...".'
        )
    for material in children(root, "material"):
        _check_material(material, f"material '{material.get('name', '')}'", label)
    links = tuple(_link(e, label) for e in children(root, "link"))
    joints = tuple(_joint(e, label) for e in children(root, "joint"))
    return Urdf(robot=UrdfRobot(name=name, links=links, joints=joints))
