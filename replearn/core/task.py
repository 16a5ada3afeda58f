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
        plant_model: for the convergence check only (:mod:`replearn.runs.check`'s band): the
            robot whose trial model stands for the plant in a law's ``learning_map`` and
            ``frozen_map``, while the law keeps the gains and the model it resolves on
            ``model``. None: ``model`` (a law never reads this field itself: the analysis
            helpers do, :attr:`plant_robot`).
    """

    reference: Reference
    model: Robot
    plant: PlantSpec = None
    plant_model: Robot | None = None

    def __init__(
        self,
        reference: Reference | Trajectory,
        model: Robot,
        plant: PlantSpec = None,
        plant_model: Robot | None = None,
    ) -> None:
        if isinstance(reference, Trajectory):
            reference = Reference(reference)
        object.__setattr__(self, "reference", reference)
        object.__setattr__(self, "model", model)
        object.__setattr__(self, "plant", plant)
        object.__setattr__(self, "plant_model", plant_model)

    @property
    def plant_robot(self) -> Robot:
        """The robot the trial model of the plant is of: ``plant_model``, else ``model``."""
        return self.model if self.plant_model is None else self.plant_model

    @property
    def nominal(self) -> Task:
        """This task without ``plant_model``: what a law resolves its gains on."""
        if self.plant_model is None:
            return self
        return Task(self.reference, self.model, self.plant)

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
