"""The one small interface every controller implements."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from replearn.options import Options
from replearn.plants.base import Measurement
from replearn.robot import Robot
from replearn.trajectory import Trajectory
from replearn.trial import Trial


@dataclass(frozen=True)
class Task:
    """What a controller is told before the first trial.

    Attributes:
        trajectory: the desired motion, repeated every trial.
        model: the nominal robot the controller believes in (not the true plant).
        force: desired contact force per sample (N), (steps + 1, m), or None.
        info: what the plant lets a controller know of its structure (constraint,
            motor inertia estimates, ...), by name.
    """

    trajectory: Trajectory
    model: Robot
    force: np.ndarray | None = None
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def dt(self) -> float:
        """Sample time, s."""
        return self.trajectory.dt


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
    #: plant kinds this law can drive.
    plants: ClassVar[tuple[str, ...]] = ("rigid",)
    #: plant kind -> name of the controller that does this law's job on that kind of plant
    #: (``neural`` on a flexible robot is ``neural-flexible``).
    variants: ClassVar[dict[str, str]] = {}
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
