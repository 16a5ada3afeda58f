"""Check a URDF as a document before Pinocchio sees it, with errors a user can act on.

Pinocchio accepts files it cannot simulate (negative masses, impossible inertias) and its
parse errors rarely name the element at fault. The file is read as a document here
(lxml, into :mod:`replearn.model.urdf_read`'s records); we check what a simulation needs and
say what to change.
"""

from __future__ import annotations

import contextlib
import difflib
import io
import os
import re
import sys
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from replearn.errors import ReplearnError, ReplearnWarning
from replearn.model.urdf_read import INERTIA_TERMS, Urdf, parse_urdf
from replearn.model.urdf_read import children as _children
from replearn.model.urdf_read import tag as _tag

MOVING_JOINT_TYPES = ("revolute", "continuous", "prismatic")
#: The joint types of the URDF format (what urdfdom, Pinocchio's reader, accepts).
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
# A number as urdfdom reads one: no decimal comma, no "1_0", no words.
_NUMBER = re.compile(r"^\s*[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\s*$")


def read_urdf(source: str | Path, label: str) -> Urdf:
    """Parse a URDF file (a path) or document (a string holding XML) without loading meshes.

    Args:
        source: path to a ``.urdf`` file, or the XML text itself.
        label: how to name the source in error messages (usually the path).

    Raises:
        ReplearnError: the file does not exist or is not a valid URDF (naming the line of
            the element at fault where there is one).
    """
    text = str(source)
    is_xml = text.lstrip().startswith("<")
    if not is_xml and not Path(text).is_file():
        raise ReplearnError(
            f"{label}: no such file. Give the path to a .urdf file, the name of a robot in "
            "replearn/robots/, or an example-robot-data name (`replearn robots` lists them)."
        )
    data = text.encode() if is_xml else Path(text).read_bytes()
    root = _check_xml(data, label)
    _check_elements(root, label)
    try:
        return parse_urdf(root, label)
    except ReplearnError:
        raise
    except Exception as exc:  # what the element checks did not foresee still says one line
        raise ReplearnError(
            f"{label}: not a valid URDF ({type(exc).__name__}: {exc}). Check that the file is "
            "well-formed XML with a <robot> root, and that every joint names existing links."
        ) from exc


def _check_xml(data: bytes, label: str) -> etree._Element:
    """Refuse a document that is not well-formed XML with a <robot> root.

    A recovering parser reads a truncated file as a robot with fewer links, so every error
    but one is refused: undeclared namespace prefixes (xacro leftovers) are let through, and
    their elements ignored, as Pinocchio's parser ignores them.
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
    if _tag(root) != "robot":
        raise ReplearnError(
            f"{label}: the root element is <{_tag(root)}>, not <robot>: this "
            "is not a URDF. Give a URDF file (an XML document with a <robot> root)."
        )
    return root


def _check_numbers(
    element: etree._Element, attributes: dict[str, int], where: str, label: str
) -> None:
    """Refuse an attribute that is not a plain number (or ``count`` of them), naming the line."""
    for attribute, count in attributes.items():
        value = element.get(attribute)
        if value is None:
            continue
        parts = value.split()
        if len(parts) != count or not all(_NUMBER.match(p) for p in parts):
            what = "a number" if count == 1 else f"{count} numbers separated by spaces"
            raise ReplearnError(
                f"{label} line {element.sourceline}: {where} has <{_tag(element)} "
                f'{attribute}="{value}">, which is not {what}. Write plain numbers with a '
                "decimal point (1.5, not 1,5)."
            )


def _check_elements(root: etree._Element, label: str) -> None:
    """What urdfdom (Pinocchio's reader) needs, checked element by element, by line.

    Every joint has a name, a known type, a ``<parent link>`` and a ``<child link>``; a
    revolute or prismatic joint has a ``<limit>`` with an effort and a velocity and
    lower <= upper; every ``<inertial>`` has a ``<mass value>`` and all six inertia terms;
    numbers are plain numbers. An effort or velocity of 0 is read as no limit, said once.

    Raises:
        ReplearnError: ``<label> line <n>: <what is wrong>; <how to fix it>``.
    """
    for element in _children(root, "link"):
        name = element.get("name")
        where = f"link '{name}'"
        if not name:
            raise ReplearnError(
                f'{label} line {element.sourceline}: a <link> has no name. Give it name="...".'
            )
        for inertial in _children(element, "inertial"):
            for origin in _children(inertial, "origin"):
                _check_numbers(origin, {"xyz": 3, "rpy": 3}, where, label)
            masses = _children(inertial, "mass")
            if not masses or masses[0].get("value") is None:
                raise ReplearnError(
                    f"{label} line {inertial.sourceline}: {where} has an <inertial> without "
                    '<mass value="...">; Pinocchio would give the link no mass and no inertia. '
                    "Add the mass in kg, or delete the <inertial> of a massless link."
                )
            _check_numbers(masses[0], {"value": 1}, where, label)
            inertias = _children(inertial, "inertia")
            missing = (
                [t for t in INERTIA_TERMS if inertias[0].get(t) is None]
                if inertias
                else list(INERTIA_TERMS)
            )
            if missing:
                line = (inertias[0] if inertias else inertial).sourceline
                raise ReplearnError(
                    f"{label} line {line}: {where} has an <inertia> without "
                    f"{', '.join(missing)}; Pinocchio would give the link no rotational inertia "
                    "(mass and centre only). Write all six terms ixx ixy ixz iyy iyz izz (0 for "
                    "the off-diagonal ones of a body on its principal axes)."
                )
            _check_numbers(inertias[0], dict.fromkeys(INERTIA_TERMS, 1), where, label)
    zero_limits: dict[str, list[str]] = {}
    for element in _children(root, "joint"):
        line = element.sourceline
        name = element.get("name")
        if not name:
            raise ReplearnError(f'{label} line {line}: a <joint> has no name. Give it name="...".')
        where = f"joint '{name}'"
        kind = element.get("type")
        if kind not in JOINT_TYPES:
            close = difflib.get_close_matches(kind or "", JOINT_TYPES, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            has = f"type '{kind}'" if kind is not None else "no type"
            raise ReplearnError(
                f"{label} line {line}: {where} has {has}{hint}; use one of "
                f"{', '.join(JOINT_TYPES)}."
            )
        for role in ("parent", "child"):
            found = _children(element, role)
            if found and found[0].get("link"):
                continue
            if found:
                raise ReplearnError(
                    f"{label} line {found[0].sourceline}: {where} has a <{role}> without "
                    f'link="..."; name the {role} link there.'
                )
            others = [_tag(c) for c in element if _tag(c)]
            close = difflib.get_close_matches(role, others, n=1, cutoff=0.6)
            hint = f" (it has <{close[0]}>: a misspelling?)" if close else ""
            raise ReplearnError(
                f'{label} line {line}: {where} has no <{role} link="..."/>{hint}; every joint '
                f"needs a <parent> and a <child>."
            )
        for origin in _children(element, "origin"):
            _check_numbers(origin, {"xyz": 3, "rpy": 3}, where, label)
        for axis in _children(element, "axis"):
            _check_numbers(axis, {"xyz": 3}, where, label)
        limits = _children(element, "limit")
        if not limits:
            if kind in ("revolute", "prismatic"):
                other = "continuous (a revolute joint without bounds)" if kind == "revolute" else ""
                fix = f", or make the joint {other}" if other else ""
                raise ReplearnError(
                    f"{label} line {line}: {where} is {kind} but has no <limit>; add <limit "
                    f'lower="..." upper="..." effort="..." velocity="..."/>{fix}.'
                )
            continue
        limit = limits[0]
        _check_numbers(
            limit, dict.fromkeys(("lower", "upper", "effort", "velocity"), 1), where, label
        )
        for attribute in ("effort", "velocity"):
            value = limit.get(attribute)
            if value is None:
                raise ReplearnError(
                    f"{label} line {limit.sourceline}: {where} has a <limit> without "
                    f'{attribute}="..."; Pinocchio refuses it. Give it ({attribute}="0" reads '
                    "as no limit)."
                )
            if float(value) == 0.0 and kind in MOVING_JOINT_TYPES:
                zero_limits.setdefault(name, []).append(attribute)
        lower, upper = float(limit.get("lower", 0.0)), float(limit.get("upper", 0.0))
        if kind in ("revolute", "prismatic") and lower > upper:
            raise ReplearnError(
                f"{label} line {limit.sourceline}: {where} has lower limit {lower:g} above its "
                f"upper limit {upper:g}; no position satisfies both. Swap them (lower <= upper)."
            )
    if zero_limits:
        said = ", ".join(f"'{j}' ({' and '.join(a)})" for j, a in zero_limits.items())
        warnings.warn(
            f"{label}: read a limit of 0 as no limit for joint(s) {said}, as URDF files often "
            "write 0 for none. Give the real limit in the file if there is one.",
            ReplearnWarning,
            stacklevel=3,
        )


def element_lines(source: str | Path) -> dict[tuple[str, str], int]:
    """``{("link" | "joint", name): line}`` of a URDF file or document, for error messages."""
    text = str(source)
    data = text.encode() if text.lstrip().startswith("<") else Path(text).read_bytes()
    root = etree.fromstring(data, parser=etree.XMLParser(recover=True))
    lines: dict[tuple[str, str], int] = {}
    for element in root if root is not None else ():
        kind, name = _tag(element), element.get("name")
        if kind in ("link", "joint") and name:
            lines.setdefault((kind, name), element.sourceline)
    return lines


def check_urdf(urdf: Urdf, label: str) -> None:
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
        mass = inertial.mass
        if not np.isfinite(mass) or mass < 0.0:
            raise ReplearnError(
                f"{label}: link '{link.name}' has mass {mass} kg; a mass must be finite and "
                ">= 0. Fix the <mass value=...> of that link."
            )
        inertia = inertial.inertia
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


@contextlib.contextmanager
def _captured_stderr() -> Iterator[io.StringIO]:
    """Catch what C and C++ code writes to file descriptor 2 (urdfdom's "Error: ..." lines).

    The text is in the yielded buffer once the block has ended; nothing reaches the terminal.
    """
    out = io.StringIO()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.write(tmp.read().decode(errors="replace"))


_SUBJECT = re.compile(r"\b(link|joint)\s*\[([^\]]*)\]", re.IGNORECASE)


def _parser_said(text: str) -> list[str]:
    """urdfdom's messages in captured text, without their "at line N in file.cpp" lines."""
    said = []
    for raw in text.splitlines():
        line = raw.strip()
        if not line or re.match(r"at line \d+ in ", line):
            continue
        said.append(re.sub(r"^(Error|Warning):\s*", "", line))
    return said


def build_model(path: str | Path, label: str) -> pin.Model:
    """Pinocchio's model of a URDF file, refused if its reader reported anything wrong.

    urdfdom, the reader inside Pinocchio, skips what it cannot parse (an ``<inertial>`` with a
    term missing, a mass it cannot read) and prints why on the C++ standard error, then
    Pinocchio builds the link with no mass or inertia. Those lines are captured (they never
    reach the terminal) and turned into one ReplearnError naming the link or joint and its
    line in the file.

    Raises:
        ReplearnError: Pinocchio failed, or its reader reported an error.
    """
    failure = None
    with _captured_stderr() as captured, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            model = pin.buildModelFromUrdf(str(path))
        except Exception as exc:  # urdfdom's failures come back as a bare ValueError
            failure = exc
    said = _parser_said(captured.getvalue())
    if failure is None and not said:
        return model
    what = "; ".join(said) if said else str(failure)
    subject = _SUBJECT.search(what)
    if subject is None:
        raise ReplearnError(
            f"{label}: Pinocchio cannot build a model from it (its URDF reader says: {what}). "
            "Fix the file there."
        )
    kind, name = subject.group(1).lower(), subject.group(2)
    line = element_lines(path).get((kind, name))
    at = f" line {line}" if line is not None else ""
    consequence = (
        "it would give the link no mass or inertia"
        if kind == "link" and failure is None
        else "Pinocchio cannot build the model"
        if failure is not None
        else "the model would not be what the file says"
    )
    raise ReplearnError(
        f"{label}{at}: Pinocchio's URDF reader cannot read {kind} '{name}' ({what}); "
        f"{consequence}. Fix that <{kind}> as the reader says (plain numbers, no XML entities)."
    )


def _body_inertia(urdf: Urdf, model: pin.Model, joint: int) -> tuple[pin.Inertia, list]:
    """The inertia the file gives joint ``joint``'s body, in its frame, and its links."""
    links = {link.name: link for link in urdf.robot.links}
    total = pin.Inertia.Zero()
    names = []
    for frame in model.frames:
        if frame.type != pin.FrameType.BODY or frame.parentJoint != joint:
            continue
        link = links.get(frame.name)
        if link is None:
            continue
        names.append(link.name)
        inertial = link.inertial
        if inertial is None:
            continue
        T = inertial.origin
        R = T[:3, :3]
        own = pin.Inertia(inertial.mass, T[:3, 3].copy(), R @ inertial.inertia @ R.T)
        total += frame.placement.act(own)
    return total, names


def check_model(model: pin.Model, urdf: Urdf, label: str, source: str | Path) -> None:
    """Refuse a Pinocchio model that disagrees with the file as :func:`read_urdf` reads it.

    Compared: the mass and inertia of every moving body (a link plus the links fixed to it)
    and every joint's position, velocity and effort limits. A disagreement means one of the
    two readers skipped or misread something; simulating would use dynamics the file does
    not describe.

    Raises:
        ReplearnError: naming the link or joint, its line, and both values.
    """
    lines = None

    def at(kind: str, name: str) -> str:
        nonlocal lines
        lines = element_lines(source) if lines is None else lines
        line = lines.get((kind, name))
        return f"{label} line {line}" if line is not None else label

    for j in range(1, model.njoints):
        expected, names = _body_inertia(urdf, model, j)
        built = model.inertias[j]
        scale = max(1.0, float(np.max(np.abs(expected.matrix()))))
        if np.allclose(built.matrix(), expected.matrix(), rtol=1e-9, atol=1e-12 * scale):
            continue
        first = names[0] if names else model.names[j]
        merged = f" (with {', '.join(names[1:])} fixed to it)" if len(names) > 1 else ""
        raise ReplearnError(
            f"{at('link', first)}: link '{first}'{merged} has mass {expected.mass:.6g} kg and "
            f"rotational inertia {np.round(expected.inertia.diagonal(), 6).tolist()} in the "
            f"file, but Pinocchio built {built.mass:.6g} kg and "
            f"{np.round(built.inertia.diagonal(), 6).tolist()}. Fix that link's <inertial> "
            "(plain numbers, all six inertia terms)."
        )
    for joint in urdf.robot.joints:
        if joint.limit is None or not model.existJointName(joint.name):
            continue
        j = model.getJointId(joint.name)
        jm = model.joints[j]
        if jm.nv != 1:
            continue
        pairs = [("velocity", joint.limit.velocity, model.velocityLimit[jm.idx_v])]
        pairs.append(("effort", joint.limit.effort, model.effortLimit[jm.idx_v]))
        if joint.type in ("revolute", "prismatic"):
            pairs.append(("lower", joint.limit.lower, model.lowerPositionLimit[jm.idx_q]))
            pairs.append(("upper", joint.limit.upper, model.upperPositionLimit[jm.idx_q]))
        for what, read, built in pairs:
            if read is None or np.isclose(float(read), float(built), rtol=1e-9, atol=1e-12):
                continue
            raise ReplearnError(
                f"{at('joint', joint.name)}: joint '{joint.name}' has {what} limit {read:g} in "
                f"the file, but Pinocchio built {built:g}. Fix that joint's <limit> (plain "
                "numbers)."
            )
