"""The text of ``--constraint``, ``--wall`` and ``--flexible``: one grammar, in one place.

Every form is ``HEAD[:KEY=VALUE]...``: a head that names the thing (a surface, a plane, or
for ``--flexible`` the stiffness), then options ``KEY=VALUE`` separated by ``:``, a value
being a number, numbers separated by ``,`` (a point, a normal, one value per joint) or a
name. :data:`GRAMMAR` is the whole of it, as ``replearn run --help`` prints it. Lengths in
m, forces in N, world frame.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from replearn.errors import ReplearnError
from replearn.model.constraints import Circle, Plane, Sphere, Surface
from replearn.model.differences import Tool
from replearn.plants.contact import DEFAULT_STIFFNESS, Wall
from replearn.plants.friction import COULOMB_SPEED, FRICTION_PRESETS, JointFriction


def _keyed(text: str, keys: tuple[str, ...], example: str) -> dict[str, str]:
    """``KEY=VALUE`` fields separated by ':' with keys among ``keys``; each key once."""
    out: dict[str, str] = {}
    for part in filter(None, (p.strip() for p in text.split(":"))):
        key, eq, value = (s.strip() for s in part.partition("="))
        key = key.lower()
        if not eq or not value or key not in keys:
            raise ReplearnError(f"{example}; cannot read '{part}' in '{text}'.")
        if key in out:
            raise ReplearnError(f"{example}; '{key}' is given twice in '{text}'.")
        out[key] = value
    return out


SURFACE_FORMS = (
    "plane:z=0.30 (or x=, y=: a plane normal to that world axis)",
    "plane:p=X,Y,Z:n=NX,NY,NZ",
    "sphere:c=X,Y,Z:r=R",
    "circle:c=X,Y,Z:r=R[:n=NX,NY,NZ] (default normal: world y, the thesis arms' plane)",
    "any of them with :frame=NAME (default: the end-effector frame)",
)


def parse_surface(text: str) -> tuple[Surface, str | None]:
    """A surface from the ``--constraint`` text, and the frame it names (or None).

    The normal's sign is not yet chosen: :meth:`Surface.facing` turns the surface to the
    robot's side. Forms: see :data:`SURFACE_FORMS`.

    Raises:
        ReplearnError: an unknown form or a bad number, with the forms that are understood.
    """
    help_text = "; ".join(SURFACE_FORMS)
    kind, _, rest = text.strip().partition(":")
    kind = kind.lower()
    if kind not in ("plane", "sphere", "circle"):
        raise ReplearnError(f"unknown constraint '{kind}' in '{text}'. Forms: {help_text}.")
    fields: dict[str, str] = {}
    for part in filter(None, rest.split(":")):
        key, eq, value = part.partition("=")
        if not eq:
            raise ReplearnError(
                f"constraint '{text}': '{part}' is not KEY=VALUE. Forms: {help_text}."
            )
        fields[key.strip().lower()] = value.strip()
    frame = fields.pop("frame", None)

    def numbers(key: str, count: int) -> np.ndarray:
        if key not in fields:
            raise ReplearnError(f"constraint '{text}': missing '{key}='. Forms: {help_text}.")
        try:
            vals = np.array([float(v) for v in fields.pop(key).split(",")])
        except ValueError:
            raise ReplearnError(
                f"constraint '{text}': '{key}=' takes {count} number(s). Forms: {help_text}."
            ) from None
        if vals.size != count or not np.all(np.isfinite(vals)):
            raise ReplearnError(
                f"constraint '{text}': '{key}=' takes {count} finite number(s); got {vals.size}."
            )
        return vals

    if kind == "plane":
        axes = [a for a in ("x", "y", "z") if a in fields]
        if axes and ("p" in fields or "n" in fields or len(axes) > 1):
            raise ReplearnError(f"constraint '{text}': give one of x=, y=, z= or p= and n=.")
        if axes:
            axis = "xyz".index(axes[0])
            point, normal = np.zeros(3), np.zeros(3)
            point[axis] = numbers(axes[0], 1)[0]
            normal[axis] = 1.0
            surface: Surface = Plane(point, normal)
        else:
            surface = Plane(numbers("p", 3), numbers("n", 3))
    elif kind == "sphere":
        surface = Sphere(numbers("c", 3), float(numbers("r", 1)[0]))
    else:
        centre, radius = numbers("c", 3), float(numbers("r", 1)[0])
        normal = numbers("n", 3) if "n" in fields else np.array([0.0, 1.0, 0.0])
        surface = Circle(centre, radius, normal)
    if fields:
        raise ReplearnError(
            f"constraint '{text}': unknown field(s) {', '.join(fields)}. Forms: {help_text}."
        )
    return surface, frame


_AXES = {"x": 0, "y": 1, "z": 2}

WALL_SYNTAX = (
    "It takes a plane and options separated by ':': 'x=0.5' or 'x>0.5' (the solid fills "
    "x > 0.5 m, pressed along +x, the thesis's (9.20)), 'z<0.3' (a table top at z = 0.3 m, "
    "pressed along -z), or 'plane:n=NX,NY,NZ:p=P' (n points into the solid; p a point "
    "PX,PY,PZ of the plane or its offset n . p, m); options k=K_e (N/m, default "
    f"{DEFAULT_STIFFNESS:g}), d=B_e (N s/m, default 0), frame=NAME (default the end effector). "
    "World frame; a thesis arm's plane is world x-z"
)


def _bad(problem: str) -> ReplearnError:
    """The error of a bad ``--wall`` text: what is wrong, then the syntax."""
    return ReplearnError(f"--wall: {problem}. {WALL_SYNTAX}.")


def _numbers(text: str, what: str) -> list[float]:
    try:
        values = [float(s) for s in text.split(",")]
    except ValueError:
        raise _bad(f"{what} '{text}' is not a number") from None
    if not all(np.isfinite(values)):
        raise _bad(f"{what} '{text}' must be finite")
    return values


def parse_wall(text: str) -> tuple[Wall, str | None]:
    """The wall and the frame (None: the end effector) of a ``--wall`` text.

    Syntax (all in the world frame, m; a thesis arm's plane is world x-z, so the arm's
    y is world z): ``AXIS=VALUE`` or ``AXIS>VALUE`` (the solid fills AXIS > VALUE, pressed
    along +AXIS: (9.20) with X_e = VALUE), ``AXIS<VALUE`` (the solid fills AXIS < VALUE,
    pressed along -AXIS: a table top), or ``plane:n=NX,NY,NZ:p=P`` with n into the solid and
    P a point ``PX,PY,PZ`` of the plane or its offset n . p. Then options ``k=K_e`` (N/m),
    ``d=B_e`` (N s/m), ``frame=NAME``. Examples: ``x=0.7``, ``x>0.7:k=5e4``, ``z<0.3:d=20``,
    ``plane:n=1,0,-1:p=0.6,0,0``.

    Raises:
        ReplearnError: anything else, with the syntax.
    """
    parts = [s.strip() for s in str(text).split(":")]
    if not parts or not parts[0]:
        raise _bad("it is empty")
    head, rest = parts[0], parts[1:]
    options: dict[str, str] = {}
    for item in rest:
        key, sep, value = (s.strip() for s in item.partition("="))
        if not sep or not value or key not in ("n", "p", "k", "d", "frame"):
            raise _bad(f"cannot read '{item}' in '{text}'")
        if key in options:
            raise _bad(f"'{key}' is given twice in '{text}'")
        options[key] = value
    if head == "plane":
        if "n" not in options or "p" not in options:
            raise _bad(f"'plane' needs n=... and p=...; got '{text}'")
        normal = np.array(_numbers(options["n"], "the normal"))
        if normal.size != 3 or not normal.any():
            raise _bad("the normal needs three numbers, not all 0")
        normal = normal / np.linalg.norm(normal)
        p = _numbers(options["p"], "the point")
        if len(p) == 1:
            point = p[0] * normal
        elif len(p) == 3:
            point = np.array(p)
        else:
            raise _bad(f"p needs one or three numbers; got '{p}'")
    else:
        if "n" in options or "p" in options:
            raise _bad(f"n= and p= go with 'plane'; got '{text}'")
        found = re.fullmatch(r"\s*([xyzXYZ])\s*([<>=])\s*(\S+)\s*", head)
        if not found:
            raise _bad(f"cannot read '{head}' in '{text}'")
        axis, op, value = found.groups()
        offset = _numbers(value, "the plane's position")
        if len(offset) != 1:
            raise _bad(f"'{head}' needs one number")
        axis = axis.lower()
        normal = np.zeros(3)
        normal[_AXES[axis]] = -1.0 if op == "<" else 1.0
        point = np.zeros(3)
        point[_AXES[axis]] = offset[0]
    stiffness = _numbers(options.get("k", str(DEFAULT_STIFFNESS)), "k")
    damping = _numbers(options.get("d", "0"), "d")
    if len(stiffness) != 1 or len(damping) != 1:
        raise _bad("k and d take one number each")
    if not stiffness[0] > 0 or not damping[0] >= 0:
        raise _bad(f"k must be > 0 and d >= 0; got '{text}'")
    return Wall(point, normal, stiffness[0], damping[0]), options.get("frame")


_FLEXIBLE_EXAMPLE = (
    "--flexible takes K[,J[,D]]: stiffness N m/rad, motor inertia kg m^2, motor damping "
    "N m s/rad, each one number or one per joint separated by ':' (e.g. 1000, 50,0.004 "
    "or 1e4:5e3,0.3:0.1), or k=K:j=J:d=D (e.g. k=1e4,5e3:j=0.3,0.1)"
)


@dataclass(frozen=True)
class JointsSpec:
    """The ``--flexible`` text read: each field one value for every joint or one per joint.

    Attributes:
        stiffness: K, N m/rad (one value, or one per joint).
        inertia: motor inertia J, kg m^2, or None (the scenario's default).
        damping: motor damping D, N m s/rad, or None (0).
    """

    stiffness: np.ndarray
    inertia: np.ndarray | None = None
    damping: np.ndarray | None = None

    def per_joint(self, dof: int) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """(K, J or None, D), one value per joint of a robot with ``dof`` joints.

        Raises:
            ReplearnError: a field with as many values as neither 1 nor ``dof``.
        """
        out: list[np.ndarray | None] = []
        names = ("stiffness K", "motor inertia J", "motor damping D")
        for name, values in zip(names, (self.stiffness, self.inertia, self.damping), strict=True):
            if values is None:
                out.append(None)
                continue
            if values.size not in (1, dof):
                raise ReplearnError(
                    f"{_FLEXIBLE_EXAMPLE}; {name} has {values.size} values but the robot has "
                    f"{dof} joints."
                )
            out.append(np.full(dof, values[0]) if values.size == 1 else values.copy())
        K, J, D = out
        assert K is not None
        return K, J, np.zeros(dof) if D is None else D


def parse_joints(text: str) -> JointsSpec:
    """The ``--flexible`` text as a :class:`JointsSpec` (the syntax alone, no robot).

    Syntax (:data:`FLEXIBLE_FORMS`): ``K``, ``K,J`` or ``K,J,D``, each field one number for
    every joint or one per joint separated by ``:`` (``K1:K2:...,J1:J2:...``); or, in the
    keyed form of the other options, ``k=K:j=J:d=D`` with per-joint values separated by
    ``,``. K in N m/rad, J in kg m^2, D in N m s/rad. Examples: ``1000``, ``50,0.004``,
    ``1e4:1e4:5e3,0.3:0.3:0.1``, ``k=1e4,5e3:j=0.3,0.1``.

    Raises:
        ReplearnError: anything else, with an example of what is expected.
    """
    example = _FLEXIBLE_EXAMPLE
    text = str(text).strip()
    if "=" in text:
        keyed = _keyed(text, ("k", "j", "d"), example)
        if "k" not in keyed:
            raise ReplearnError(f"{example}; '{text}' has no k=.")
        text = ",".join(keyed[key].replace(",", ":") for key in ("k", "j", "d") if key in keyed)
        if "d" in keyed and "j" not in keyed:
            raise ReplearnError(f"{example}; d= needs j= too in '{text}'.")
    fields = [f.strip() for f in text.split(",")]
    if not 1 <= len(fields) <= 3 or any(not f for f in fields):
        raise ReplearnError(f"{example}; got '{text}'.")
    names = ("stiffness K", "motor inertia J", "motor damping D")
    values = []
    for name, field in zip(names, fields, strict=False):
        try:
            arr = np.array([float(p) for p in field.split(":")])
        except ValueError:
            raise ReplearnError(f"{example}; '{field}' is not a number.") from None
        damping_field = name.startswith("motor damping")
        if not np.all(np.isfinite(arr)) or np.any(arr < 0 if damping_field else arr <= 0):
            sign = ">= 0" if damping_field else "> 0"
            raise ReplearnError(f"{example}; {name} must be finite and {sign}, got '{field}'.")
        values.append(arr)
    return JointsSpec(*values)


def parse_flexible(text: str, dof: int | None) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Stiffness, motor inertia (None if not given) and damping from ``--flexible`` text.

    :func:`parse_joints`, then one value per joint of ``dof`` (None: as given).
    """
    spec = parse_joints(text)
    if dof is not None:
        return spec.per_joint(dof)
    D = spec.damping if spec.damping is not None else np.zeros(1)
    return spec.stiffness, spec.inertia, D


FLEXIBLE_FORMS = (
    "K, K,J or K,J,D: stiffness N m/rad, motor inertia kg m^2, motor damping N m s/rad, "
    "each one number or one per joint separated by ':' (1000, 50,0.004, 1e4:5e3,0.3:0.1)",
    "k=K:j=J:d=D, per-joint values separated by ',' (k=1e4,5e3:j=0.3,0.1)",
    "without J each motor gets half the link inertia its joint sees at the reference posture",
)

#: the whole grammar, for ``replearn run --help`` and the README.
GRAMMAR = (
    "--constraint SURFACE (the end effector stays on it): "
    + "; ".join(SURFACE_FORMS)
    + ".  --wall PLANE (a compliant surface to press on): "
    + WALL_SYNTAX
    + ".  --flexible JOINTS: "
    + "; ".join(FLEXIBLE_FORMS)
    + "."
)


# -- the true robot's differences from its URDF: --tool and --joint-friction ------------------
TOOL_FORMS = (
    "MASS (kg: a 3 cm solid sphere at the end effector, as --payload)",
    "MASS:c=X,Y,Z (its centre in the frame, m)",
    "...:i=IXX,IYY,IZZ[,IXY,IXZ,IYZ] (its inertia about its centre, frame axes, kg m^2)",
    "...:frame=NAME (default: the end-effector frame)",
)


def parse_tool(text: str) -> Tool:
    """The :class:`~replearn.model.differences.Tool` of a ``--tool`` text (:data:`TOOL_FORMS`).

    Raises:
        ReplearnError: a bad number or an impossible body, with the forms.
    """
    example = "--tool takes " + "; ".join(TOOL_FORMS)
    head, _, rest = str(text).strip().partition(":")
    keyed = _keyed(rest, ("c", "i", "frame"), example)

    def numbers(value: str, sizes: tuple[int, ...], what: str) -> list[float]:
        try:
            out = [float(p) for p in value.split(",")]
        except ValueError:
            raise ReplearnError(f"{example}; {what} '{value}' is not numbers.") from None
        if len(out) not in sizes or not all(np.isfinite(out)):
            counts = " or ".join(str(s) for s in sizes)
            raise ReplearnError(f"{example}; {what} takes {counts} finite numbers; got '{value}'.")
        return out

    mass = numbers(head, (1,), "the mass")[0]
    centre = tuple(numbers(keyed["c"], (3,), "c=")) if "c" in keyed else (0.0, 0.0, 0.0)
    inertia = None
    if "i" in keyed:
        v = numbers(keyed["i"], (3, 6), "i=")
        xx, yy, zz = v[:3]
        xy, xz, yz = v[3:] if len(v) == 6 else (0.0, 0.0, 0.0)
        inertia = ((xx, xy, xz), (xy, yy, yz), (xz, yz, zz))
    return Tool(mass, centre, inertia, keyed.get("frame"))  # type: ignore[arg-type]


FRICTION_FORMS = (
    "panda (the Panda's identified sigmoid friction, Gaz et al. 2019)",
    f"coulomb:fc=F_C[:fv=F_V][:vs=V_S]: F_V q' + F_C tanh(q'/V_S) (N m, N m s/rad, "
    f"V_S default {COULOMB_SPEED:g} rad/s)",
    "sigmoid:fc=F_C:s=S[:offset=O][:fv=F_V]: F_C/(1+exp(-S(q'+O))) - F_C/(1+exp(-S O)) + F_V q' "
    "(N m, s/rad, rad/s, N m s/rad)",
    "each value one number for every joint or one per joint separated by ','",
)


def parse_friction(text: str) -> JointFriction:
    """The :class:`~replearn.plants.friction.JointFriction` of a ``--joint-friction`` text.

    Forms: :data:`FRICTION_FORMS`. Per-joint values are checked against the robot later
    (:meth:`JointFriction.for_joints`).

    Raises:
        ReplearnError: an unknown form or preset, a bad number, with the forms.
    """
    example = "--joint-friction takes " + "; ".join(FRICTION_FORMS)
    head, _, rest = str(text).strip().partition(":")
    head = head.strip().lower()
    if head in FRICTION_PRESETS:
        if rest.strip():
            raise ReplearnError(f"{example}; the preset '{head}' takes no options.")
        return FRICTION_PRESETS[head]
    forms = {"coulomb": ("fc", "fv", "vs"), "sigmoid": ("fc", "s", "offset", "fv")}
    if head not in forms:
        raise ReplearnError(f"{example}; unknown form '{head}'.")
    keyed = _keyed(rest, forms[head], example)
    needed = ("fc",) if head == "coulomb" else ("fc", "s")
    missing = [k for k in needed if k not in keyed]
    if missing:
        form = next(f for f in FRICTION_FORMS if f.startswith(f"{head}:"))
        raise ReplearnError(
            f"--joint-friction {str(text).strip()}: {' and '.join(f'{k}=' for k in missing)} "
            f"{'is' if len(missing) == 1 else 'are'} missing ({head} needs it); its form is "
            f"{form}."
        )

    def values(key: str, default: float) -> np.ndarray:
        if key not in keyed:
            return np.array([default])
        try:
            return np.array([float(p) for p in keyed[key].split(",")])
        except ValueError:
            raise ReplearnError(f"{example}; {key}= '{keyed[key]}' is not numbers.") from None

    name = f"--joint-friction {text.strip()}"
    if head == "coulomb":
        speed = values("vs", COULOMB_SPEED)
        return JointFriction.coulomb(values("fc", 0.0), values("fv", 0.0), speed, name)
    fc, s, offset, fv = (values(k, 0.0) for k in ("fc", "s", "offset", "fv"))
    return JointFriction(fc, s, offset, fv, name)
