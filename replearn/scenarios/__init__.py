"""Scenarios: what ``--constraint``, ``--wall`` and ``--flexible`` describe, built on a robot.

The text grammar is :mod:`replearn.scenarios.grammar`; the starts and paths on a surface
:mod:`~replearn.scenarios.surface`, on a wall :mod:`~replearn.scenarios.wall`; the plants
themselves (:mod:`replearn.plants`) hold dynamics only.
"""

from __future__ import annotations

from replearn.errors import ReplearnError
from replearn.model.robot import Robot
from replearn.motion.reference import Reference
from replearn.motion.trajectory import THESIS_TRAJECTORIES, Trajectory, named_trajectory
from replearn.plants.rigid import RigidPlant
from replearn.scenarios.flexible import flexible_plant
from replearn.scenarios.setup import Setup
from replearn.scenarios.surface import surface_setup
from replearn.scenarios.wall import wall_setup

__all__ = ["ARM_TRAJECTORY", "Setup", "default_duration", "make_setup", "trajectory_for"]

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


def default_duration(robot: str, trajectory: str = "auto", plant: str = "rigid") -> float:
    """The trial length, s, of ``--trajectory`` on the robot named ``robot`` without --duration.

    Known before anything is built, so that a run's number of samples can be checked first.
    """
    if plant in ("constraint", "wall"):
        return DEFAULT_DURATION
    name = ARM_TRAJECTORY.get(robot, "default") if trajectory == "auto" else trajectory
    if name in THESIS_TRAJECTORIES:
        return float(THESIS_TRAJECTORIES[name][1])
    return DEFAULT_DURATION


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
    chosen = [
        k for k, v in (("flexible", flexible), ("constraint", constraint), ("wall", wall)) if v
    ]
    if len(chosen) > 1:
        raise ReplearnError(f"choose one of --flexible, --constraint, --wall; got {chosen}.")
    if force is not None and not (constraint or wall):
        raise ReplearnError("--force needs a surface to press on: add --constraint or --wall.")
    if constraint:
        return surface_setup(robot, constraint, force=force, duration=duration, dt=dt)
    if wall:
        return wall_setup(robot, wall, force=force, duration=duration, dt=dt)
    traj = trajectory_for(robot, trajectory, duration, dt)
    plant = flexible_plant(robot, flexible) if flexible else RigidPlant(robot)
    return Setup(plant, Reference(traj))
