"""The one small interface every controller implements."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar, Union

import numpy as np

from replearn.errors import ReplearnError
from replearn.options import Options
from replearn.plants.base import Measurement, Plant
from replearn.plants.rigid import RigidPlant
from replearn.reference import Reference
from replearn.robot import Robot
from replearn.trajectory import Trajectory
from replearn.trial import Trial

if TYPE_CHECKING:
    from replearn.constraints import Constraint
    from replearn.plants.contact import WallContact
    from replearn.plants.flexible import FlexibleJoints

T = TypeVar("T")


#: what a plant may tell a controller of itself (``Plant.spec``): its joints' springs and
#: motors, its constraint, or its wall; None for a rigid robot.
PlantSpec = Union["FlexibleJoints", "Constraint", "WallContact", None]


@dataclass(frozen=True)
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

    def __post_init__(self) -> None:
        if isinstance(self.reference, Trajectory):
            object.__setattr__(self, "reference", Reference(self.reference))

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

    def plant_spec(self, kind: type[T], law: str, option: str) -> T:
        """The plant's spec of type ``kind``, or a ReplearnError that says how to run ``law``.

        ``option`` is the command-line flag of that kind of plant (``--constraint``).
        """
        if not isinstance(self.plant, kind):
            raise ReplearnError(
                f"controller '{law}' needs the plant's {kind.__name__} in its Task "
                f"(Task(..., plant=...)); run it on such a plant ({option})."
            )
        return self.plant


class Controller(ABC):
    """A learning controller: feedback now, memory from the last trial.

    The trial loop calls :meth:`reset` once, then for each trial :meth:`start_trial`, then
    :meth:`command` at every sample, then :meth:`learn` with the finished trial. Classic ILC
    laws work in ``learn`` (between trials); adaptive laws in ``command`` (within a trial);
    the two-mode laws in both.
    """

    #: what ``--controller`` takes.
    name: ClassVar[str]
    #: one line for ``replearn controllers``: what it is and its thesis equations.
    summary: ClassVar[str]
    #: the plant types this law can drive.
    plants: ClassVar[tuple[type[Plant], ...]] = (RigidPlant,)
    #: plant type -> name of the controller that does this law's job on that type of plant
    #: (``neural`` on a flexible robot is ``neural-flexible``).
    variants: ClassVar[dict[type[Plant], str]] = {}
    #: why the law runs on no other plant (one line), for a law without RigidPlant in
    #: ``plants`` (no adapter carries it elsewhere; :func:`replearn.adapters.refusal`).
    plant_reason: ClassVar[str] = ""
    #: the thesis equations this law implements, ranges expanded ("(2.16)", "(2.17)", ...).
    equations: ClassVar[tuple[str, ...]] = ()
    #: the law's options: a frozen dataclass declared once (units, defaults, checks).
    Options: ClassVar[type[Options]] = Options

    options: Options
    task: Task

    def __init__(self, options: Options | None = None, **values: Any) -> None:
        """Take an ``Options`` instance, or the options by keyword (checked by ``Options``)."""
        if options is not None and values:
            raise TypeError("give the options as one Options object or by keyword, not both")
        if options is None:
            options = type(self).Options.from_mapping(values)
        elif not isinstance(options, type(self).Options):
            raise TypeError(
                f"{type(self).__name__} takes {type(self).Options.__name__}, "
                f"not {type(options).__name__}"
            )
        self.options = options

    def reset(self, task: Task) -> None:
        """Forget everything learned and get ready for the first trial of ``task``."""
        self.task = task

    def start_trial(self, index: int) -> None:
        """Get ready for trial ``index`` (1 for the first); weights stay fixed within it."""

    @abstractmethod
    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """The command at sample i from the measurement y: (feedback part, feedforward part).

        The torque applied is their sum (then saturated), held over [t_i, t_{i+1}).
        """

    def learn(self, trial: Trial) -> None:
        """Update the memory from a finished trial (between trials)."""

    def record(self) -> dict[str, Any]:
        """Anything to store in the trial's ``extras`` at its end (e.g. estimates)."""
        return {}
