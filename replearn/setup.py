"""What ``replearn run`` options describe: a plant, its desired motion and force."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from replearn.errors import ReplearnError
from replearn.plants.base import Plant
from replearn.plants.rigid import RigidPlant
from replearn.robot import Robot
from replearn.trajectory import THESIS_TRAJECTORIES, Trajectory, named_trajectory

#: the thesis trajectory that goes with each shipped thesis arm (``--trajectory auto``).
ARM_TRAJECTORY = {
    "two_link_ch4": "ch4",
    "two_link_ch5": "ch8",
    "two_link_ch8": "ch8",
    "two_link_ch10": "ch10",
    "one_link_ch6": "ch6",
}


@dataclass(frozen=True)
class Setup:
    """A plant and what it is asked to do.

    Attributes:
        plant: the true system.
        trajectory: the desired motion (of the links).
        force: desired contact force per sample (N), (steps + 1, m), or None.
        info: what the plant lets a controller know (handed over in the Task).
    """

    plant: Plant
    trajectory: Trajectory
    force: np.ndarray | None = None
    info: dict[str, Any] = field(default_factory=dict)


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
        flexible: ``K[,J]`` for flexible joints (``replearn.plants.flexible``).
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
        from replearn.plants.constrained import setup_from_option

        return setup_from_option(robot, constraint, force=force, duration=duration, dt=dt)
    if wall:
        from replearn.plants.contact import setup_from_option

        return setup_from_option(robot, wall, force=force, duration=duration, dt=dt)
    traj = trajectory_for(robot, trajectory, duration, dt)
    if flexible:
        from replearn.plants.flexible import plant_from_option

        plant = plant_from_option(robot, flexible)
        # The controller may know the nominal stiffness and motor inertia (ch. 6 estimates).
        return Setup(plant, traj, info=dict(plant.info))
    return Setup(RigidPlant(robot), traj)
