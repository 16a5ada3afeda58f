"""What a controller is told before the first trial: the reference, the model, the plant's spec."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, TypeVar, Union

import numpy as np

from replearn.errors import ReplearnError
from replearn.model.robot import Robot
from replearn.motion.reference import Reference
from replearn.motion.trajectory import Trajectory

if TYPE_CHECKING:
    from replearn.model.constraints import Constraint
    from replearn.plants.contact import WallContact
    from replearn.plants.flexible import FlexibleJoints

T = TypeVar("T")


#: what a plant may tell a controller of itself (``Plant.spec``): its joints' springs and
#: motors, its constraint, or its wall; None for a rigid robot.
PlantSpec = Union["FlexibleJoints", "Constraint", "WallContact", None]


@dataclasses.dataclass(frozen=True, init=False)
class Task:
    """What a controller is told before the first trial.

    Attributes:
        reference: the desired motion (and force), repeated every trial; a bare
            Trajectory is taken as a reference without force.
        model: the nominal robot the controller believes in (not the true plant).
        plant: what the controller may know of the plant beyond the rigid robot (its
            ``spec``: FlexibleJoints, a Constraint, a WallContact), or None.
    """

    reference: Reference
    model: Robot
    plant: PlantSpec = None

    def __init__(
        self, reference: Reference | Trajectory, model: Robot, plant: PlantSpec = None
    ) -> None:
        if isinstance(reference, Trajectory):
            reference = Reference(reference)
        object.__setattr__(self, "reference", reference)
        object.__setattr__(self, "model", model)
        object.__setattr__(self, "plant", plant)

    @property
    def trajectory(self) -> Trajectory:
        """The desired motion."""
        return self.reference.trajectory

    @property
    def force(self) -> np.ndarray | None:
        """Desired contact force per sample, N, (steps + 1, m), or None."""
        return self.reference.force

    @property
    def dt(self) -> float:
        """Sample time, s."""
        return self.trajectory.dt

    def plant_spec(self, kind: type[T], law: str, option: str) -> T:  # kind may be abstract
        """The plant's spec of type ``kind``, or a ReplearnError that says how to run ``law``.

        ``option`` is the command-line flag of that kind of plant (``--constraint``).
        """
        if not isinstance(self.plant, kind):
            raise ReplearnError(
                f"controller '{law}' needs the plant's {kind.__name__} in its Task "
                f"(Task(..., plant=...)); run it on such a plant ({option})."
            )
        return self.plant
