"""Flexible joints on any robot (ch. 6): the plant of ``--flexible``, with its defaults."""

from __future__ import annotations

import warnings

import numpy as np

from replearn.errors import ReplearnWarning
from replearn.model.robot import Robot
from replearn.plants.flexible import STABLE_STEP, FlexiblePlant
from replearn.scenarios.grammar import JointsSpec, parse_joints

#: motor inertia when ``--flexible K`` gives none, as a fraction of the link inertia the joint
#: sees at the robot's reference posture (our choice; the ch. 6 link has J / I = 0.13, and a
#: geared motor's reflected inertia is usually of the order of its link's).
DEFAULT_MOTOR_INERTIA_FRACTION = 0.5


def default_motor_inertia(robot: Robot) -> np.ndarray:
    """J when none is given: :data:`DEFAULT_MOTOR_INERTIA_FRACTION` of diag M(reference).

    Our choice, not the thesis's; kg m^2 per joint.
    """
    diag = np.diag(robot.mass_matrix(robot.reference))
    return DEFAULT_MOTOR_INERTIA_FRACTION * np.maximum(diag, 1e-6)


def flexible_plant(robot: Robot, text: str | JointsSpec) -> FlexiblePlant:
    """The plant of ``replearn run ROBOT --flexible K[,J[,D]]``.

    Syntax: :func:`~replearn.scenarios.grammar.parse_joints` (the text, or what it returns).

    Without J, each motor gets :func:`default_motor_inertia`. Warns (ReplearnWarning) when the
    springs are too stiff for RK4 at the default 1 ms step (the
    simulator then splits each step, :meth:`FlexiblePlant.substeps`).
    """
    spec = parse_joints(text) if isinstance(text, str) else text
    stiffness, inertia, damping = spec.per_joint(robot.dof)
    if inertia is None:
        inertia = default_motor_inertia(robot)
    plant = FlexiblePlant(robot, stiffness, inertia, damping)
    w = plant.fastest_frequency()
    parts = plant.substeps(1e-3)
    if parts > 1:
        warnings.warn(
            f"the stiffest joint mode of {robot.name} is {w:.0f} rad/s: RK4 at dt = 1 ms is "
            f"unstable above {STABLE_STEP / 1e-3:.0f} rad/s, so each 1 ms step is integrated "
            f"in {parts} parts (the command held; slower). A lower K or a larger J avoids it.",
            ReplearnWarning,
            stacklevel=2,
        )
    return plant
