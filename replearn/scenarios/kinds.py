"""The kinds of plant a run can have, in one table: rigid, flexible, constraint, wall.

Each :class:`PlantKind` says its flag (``--flexible``, ``--constraint``, ``--wall``), the
plant class it makes, how its text is read (:mod:`replearn.scenarios.grammar`, once, into a
typed spec) and how its scenario is built on a robot. The run description
(:class:`replearn.runs.config.PlantConfig`), :func:`replearn.runs.api.build`, the sweep's
axes and :func:`make_setup` read this table and nothing else.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from replearn.errors import ReplearnError
from replearn.model.robot import Robot
from replearn.motion.reference import Reference
from replearn.motion.trajectory import THESIS_TRAJECTORIES, Trajectory, named_trajectory
from replearn.plants.base import Plant
from replearn.plants.constrained import ConstrainedPlant
from replearn.plants.contact import ContactPlant
from replearn.plants.flexible import FlexiblePlant
from replearn.plants.rigid import RigidPlant
from replearn.scenarios.flexible import flexible_plant
from replearn.scenarios.grammar import parse_joints, parse_surface, parse_wall
from replearn.scenarios.setup import Setup
from replearn.scenarios.surface import surface_setup
from replearn.scenarios.wall import wall_setup

#: the length of a motion on a surface or a wall, and of the default motion, s.
DEFAULT_DURATION = 2.0

#: the thesis trajectory that goes with each shipped thesis arm (``--trajectory auto``).
ARM_TRAJECTORY = {
    "two_link_ch4": "ch4",
    "two_link_ch5": "ch8",
    "two_link_ch8": "ch8",
    "two_link_ch10": "ch10",
    "one_link_ch6": "ch6",
}


def trajectory_for(robot: Robot, name: str, duration: float | None, dt: float) -> Trajectory:
    """The motion ``--trajectory`` names: 'auto', 'default', or a thesis trajectory.

    'auto' is the thesis motion of a thesis arm, and the default motion of any other robot.
    """
    if name == "auto":
        name = ARM_TRAJECTORY.get(robot.name, "default")
    if name != "default" and name not in THESIS_TRAJECTORIES:
        raise ReplearnError(
            f"unknown trajectory '{name}'; choose auto, default, or "
            f"{', '.join(THESIS_TRAJECTORIES)}."
        )
    return named_trajectory(name, robot, duration, dt)


#: builds a kind's scenario: (robot, its parsed spec, force N, trajectory name, duration s,
#: dt s) -> the plant and its reference.
Build = Callable[[Robot, Any, "float | None", str, "float | None", float], Setup]


def _rigid(robot: Robot, spec: Any, force: float | None, trajectory: str,
           duration: float | None, dt: float) -> Setup:  # fmt: skip
    return Setup(RigidPlant(robot), Reference(trajectory_for(robot, trajectory, duration, dt)))


def _flexible(robot: Robot, spec: Any, force: float | None, trajectory: str,
              duration: float | None, dt: float) -> Setup:  # fmt: skip
    traj = trajectory_for(robot, trajectory, duration, dt)
    return Setup(flexible_plant(robot, spec), Reference(traj))


def _constraint(robot: Robot, spec: Any, force: float | None, trajectory: str,
                duration: float | None, dt: float) -> Setup:  # fmt: skip
    return surface_setup(robot, spec, force=force, duration=duration, dt=dt)


def _wall(robot: Robot, spec: Any, force: float | None, trajectory: str,
          duration: float | None, dt: float) -> Setup:  # fmt: skip
    return wall_setup(robot, spec, force=force, duration=duration, dt=dt)


@dataclass(frozen=True)
class PlantKind:
    """One kind of plant around the robot.

    Attributes:
        name: what ``[plant] kind`` says ('rigid', 'flexible', 'constraint', 'wall').
        flag: the command-line flag that gives its spec, or None (the rigid robot).
        plant: the plant class it makes.
        example: a spec of this kind, for error messages.
        presses: a surface to press on: takes ``--force`` and makes its own motion on it.
        parse: the spec's text -> its typed form (None for the rigid robot).
        build: the scenario on a robot (:data:`Build`).
    """

    name: str
    flag: str | None
    plant: type[Plant]
    example: str
    presses: bool
    parse: Callable[[str], Any] | None
    build: Build


#: every kind, the rigid robot first.
KINDS: dict[str, PlantKind] = {
    k.name: k
    for k in (
        PlantKind("rigid", None, RigidPlant, "", False, None, _rigid),
        PlantKind("flexible", "--flexible", FlexiblePlant, "1e4,0.1", False, parse_joints,
                  _flexible),
        PlantKind("constraint", "--constraint", ConstrainedPlant, "plane:z=0.30", True,
                  parse_surface, _constraint),
        PlantKind("wall", "--wall", ContactPlant, "x>0.7", True, parse_wall, _wall),
    )
}  # fmt: skip

#: the kinds that wrap the robot, each a keyword of :func:`make_setup` and ``replearn.run``.
WRAPPERS = tuple(name for name, k in KINDS.items() if k.flag is not None)
#: the plant's keywords: one wrapper's spec, and the force.
PLANT_KEYS = (*WRAPPERS, "force")


def plant_kind(name: str) -> PlantKind:
    """The kind called ``name``.

    Raises:
        ReplearnError: an unknown kind, with the nearest one.
    """
    if name in KINDS:
        return KINDS[name]
    near = difflib.get_close_matches(str(name), KINDS, n=1)
    hint = f" (did you mean '{near[0]}'?)" if near else ""
    raise ReplearnError(f"plant kind '{name}' is unknown{hint}; choose one of {', '.join(KINDS)}.")


def chosen_kind(specs: dict[str, Any], force: float | None) -> tuple[str, Any]:
    """The one kind given among the wrappers' keywords (``{"constraint": "plane:z=0.3"}``).

    Returns (kind name, its spec text or None for the rigid robot).

    Raises:
        ReplearnError: more than one wrapper, or a force without a surface to press on.
    """
    given = [(k, v) for k, v in specs.items() if k in WRAPPERS and v is not None]
    if len(given) > 1:
        flags = ", ".join(str(KINDS[k].flag) for k in WRAPPERS)
        raise ReplearnError(f"choose one of {flags}; got {', '.join(k for k, _ in given)}.")
    name, spec = given[0] if given else ("rigid", None)
    if force is not None and not KINDS[name].presses:
        raise ReplearnError("--force needs a surface to press on: add --constraint or --wall.")
    return name, spec


def default_duration(robot: str, trajectory: str = "auto", plant: str = "rigid") -> float:
    """The trial length, s, of ``--trajectory`` on the robot named ``robot`` without --duration.

    Known before anything is built, so that a run's number of samples can be checked first.
    """
    if plant_kind(plant).presses:
        return DEFAULT_DURATION
    name = ARM_TRAJECTORY.get(robot, "default") if trajectory == "auto" else trajectory
    if name in THESIS_TRAJECTORIES:
        return float(THESIS_TRAJECTORIES[name][1])
    return DEFAULT_DURATION


def make_setup(
    robot: Robot,
    *,
    trajectory: str = "auto",
    duration: float | None = None,
    dt: float = 1e-3,
    flexible: str | None = None,
    constraint: str | None = None,
    wall: str | None = None,
    force: float | None = None,
) -> Setup:
    """Build the plant (rigid, or one of ``flexible``, ``constraint``, ``wall``) and its task.

    Args:
        robot: the true rigid robot.
        trajectory: see :func:`trajectory_for` (surfaces make their own motion on them).
        duration: s; None for the trajectory's own.
        dt: sample time, s.
        flexible: flexible joints, ``K[,J[,D]]``.
        constraint: a surface the end effector stays on, e.g. ``plane:z=0.30``.
        wall: a compliant surface the end effector presses on (ch. 9).
        force: desired contact force, N (with ``constraint`` or ``wall``).
    """
    specs = {"flexible": flexible or None, "constraint": constraint or None, "wall": wall or None}
    name, text = chosen_kind(specs, force)
    kind = KINDS[name]
    parsed = None if kind.parse is None else kind.parse(text)
    return kind.build(robot, parsed, force, trajectory, duration, dt)
