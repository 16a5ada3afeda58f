"""The robot's geometry for MeshCat: its URDF's visuals, meshes resolved, else a skeleton."""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from replearn.errors import ReplearnError, ReplearnWarning

_MESH_SUFFIXES = (".dae", ".obj", ".stl")


@dataclass
class RobotGeometry:
    """A robot's kinematic model with the geometry to draw.

    Attributes:
        model: the Pinocchio model the geometry hangs on; its configuration is the Robot's
            (``robot.configuration(q)``), same joints, same reduction.
        visual: the geometry to draw the robot with.
        collision: the collision geometry, or None (used for a light-weight ghost).
        skeleton: True when ``visual`` is replearn's stick figure (no URDF geometry).
    """

    model: pin.Model
    visual: pin.GeometryModel
    collision: pin.GeometryModel | None
    skeleton: bool = False

    @property
    def uses_mesh_files(self) -> bool:
        """Whether the visual geometry reads mesh files (heavy to embed twice)."""
        return any(
            Path(g.meshPath).suffix.lower() in _MESH_SUFFIXES for g in self.visual.geometryObjects
        )


def robot_geometry(robot: Any) -> RobotGeometry:
    """The visual (and collision) geometry of a replearn Robot, reduced like the Robot.

    The geometry is built on the full model of the Robot's URDF (``robot.source``) and reduced
    with :func:`pinocchio.buildReducedModel` at the configuration the Robot's locked joints
    (``robot.locked``) were held at, as :mod:`replearn.model.loading` does. A mesh file that cannot
    be found is left out with a :class:`ReplearnWarning`. A Robot without a URDF file (made in
    Python), or a URDF without any visual geometry, is drawn as a stick figure: a sphere at
    each joint and a rod to the next joint and to the end-effector frame.
    """
    source = getattr(robot, "source", None)
    if source is None or not Path(source).is_file():
        return RobotGeometry(robot.model, _skeleton(robot.model, robot.ee_frame_id), None, True)
    urdf_dir = Path(source).resolve().parent
    dirs = [Path(d) for d in getattr(robot, "package_dirs", ()) if Path(d).resolve() != urdf_dir]
    dirs.append(urdf_dir)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            full = pin.buildModelFromUrdf(str(source))
        visual = _geometry(full, source, dirs, "visual", pin.GeometryType.VISUAL)
        collision = _geometry(full, source, dirs, "collision", pin.GeometryType.COLLISION)
    except (ValueError, RuntimeError) as exc:
        warnings.warn(
            f"{robot.name}: cannot read the geometry of {source} ({exc}); drawing a stick figure.",
            ReplearnWarning,
            stacklevel=2,
        )
        return RobotGeometry(robot.model, _skeleton(robot.model, robot.ee_frame_id), None, True)
    model = full
    if robot.locked is not None:
        names, q_full = robot.locked
        ids = [full.getJointId(n) for n in names]
        model, (visual, collision) = pin.buildReducedModel(full, [visual, collision], ids, q_full)
    if [model.names[i] for i in range(model.njoints)] != list(robot.model.names):
        raise ReplearnError(
            f"{robot.name}: the model rebuilt from {source} for drawing has joints "
            f"{list(model.names)[1:]}, the robot has {list(robot.model.names)[1:]}; "
            "draw a robot loaded with replearn.load_robot."
        )
    if visual.ngeoms == 0:
        return RobotGeometry(model, _skeleton(model, model.getFrameId(robot.ee_frame)), None, True)
    return RobotGeometry(model, visual, collision if collision.ngeoms else None)


def _geometry(
    model: pin.Model, source: str, dirs: Sequence[Path], tag: str, kind: pin.GeometryType
) -> pin.GeometryModel:
    """One geometry model of a URDF, with mesh paths made absolute and missing meshes left out."""
    tree = ET.parse(source)
    for link in tree.getroot().iter("link"):
        for element in list(link.findall(tag)):
            mesh = element.find("geometry/mesh")
            if mesh is None:
                continue
            found = resolve_mesh(mesh.get("filename", ""), dirs)
            if found is None:
                warnings.warn(
                    f"{Path(source).name}: {tag} mesh '{mesh.get('filename')}' of link "
                    f"'{link.get('name')}' not found (looked in {', '.join(map(str, dirs))}); "
                    "it is not drawn.",
                    ReplearnWarning,
                    stacklevel=3,
                )
                link.remove(element)
            else:
                mesh.set("filename", str(found))
    text = ET.tostring(tree.getroot(), encoding="unicode")
    return pin.buildGeomFromUrdfString(model, text, kind)


def resolve_mesh(filename: str, dirs: Sequence[Path]) -> Path | None:
    """The file a URDF mesh name points to, or None.

    ``package://pkg/rest`` is looked for as ``pkg/rest`` and as ``rest`` under each of ``dirs``
    and their parents (example-robot-data's package directories sit below the folder that
    holds ``example-robot-data/``); ``file://`` and plain paths are taken as they are or
    relative to the URDF's folder (the last of ``dirs``).
    """
    if not filename:
        return None
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        tails = [rest, rest.split("/", 1)[1] if "/" in rest else rest]
        for d in dirs:
            for base in [d, *list(d.resolve().parents)[:3]]:
                for tail in tails:
                    candidate = base / tail
                    if candidate.is_file():
                        return candidate.resolve()
        return None
    path = Path(filename[len("file://") :] if filename.startswith("file://") else filename)
    if not path.is_absolute() and dirs:
        path = dirs[-1] / path
    return path.resolve() if path.is_file() else None


def _skeleton(model: pin.Model, ee_frame_id: int) -> pin.GeometryModel:
    """A stick figure: a sphere at each joint, a rod to each child joint and to the tool frame."""
    import coal

    geom = pin.GeometryModel()
    ends: list[tuple[int, np.ndarray]] = []
    for j in range(1, model.njoints):
        ends.append((model.parents[j], model.jointPlacements[j].translation))
    frame = model.frames[ee_frame_id]
    ends.append((frame.parentJoint, frame.placement.translation))
    size = max([float(np.linalg.norm(p)) for _, p in ends] + [0.05])
    radius = 0.04 * size
    grey, orange = np.array([0.6, 0.6, 0.65, 1.0]), np.array([0.95, 0.55, 0.1, 1.0])
    for j in range(model.njoints):
        obj = pin.GeometryObject(f"joint{j}", j, pin.SE3.Identity(), coal.Sphere(1.5 * radius))
        obj.meshColor = grey
        geom.addGeometryObject(obj)
    for k, (parent, p) in enumerate(ends):
        length = float(np.linalg.norm(p))
        if length < 1e-9:
            continue
        # coal's cylinder is along its z axis: turn z onto the rod and centre it.
        rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), p / length).matrix()
        placement = pin.SE3(rotation, 0.5 * p)
        obj = pin.GeometryObject(f"rod{k}", parent, placement, coal.Cylinder(radius, length))
        obj.meshColor = orange
        geom.addGeometryObject(obj)
    return geom
