"""What every plant offers the trial loop: a state, its derivative, and what is measured."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar, NamedTuple

import numpy as np

from replearn.model.robot import Robot


class Measurement(NamedTuple):
    """What a controller sees at one sample.

    Attributes:
        q: link positions, rad (or m), shape (dof,).
        v: link velocities, rad/s (or m/s), shape (dof,).
        motor_q: motor positions (flexible joints), rad, or None.
        motor_v: motor velocities (flexible joints), rad/s, or None.
        force: measured contact force (N), shape (m,), or None.
    """

    q: np.ndarray
    v: np.ndarray
    motor_q: np.ndarray | None = None
    motor_v: np.ndarray | None = None
    force: np.ndarray | None = None


class Plant(ABC):
    """A system the controller drives: a state x = (positions, velocities) and x' = f(x, u).

    The state vector is laid out positions first, then velocities of the same length, so
    that the semi-implicit Euler integrator can treat any plant.
    """

    #: the rigid robot this plant is made of (the link side of a flexible-joint robot).
    robot: Robot

    @property
    def dof(self) -> int:
        """Number of commands (torques), one per actuated joint."""
        return self.robot.dof

    #: a word for what this plant is, for messages and the JSON ('rigid', 'flexible',
    #: 'constrained', 'contact'); laws match plants by type, not by this word.
    kind: ClassVar[str] = "rigid"
    #: the thesis equations of this plant's dynamics, ranges expanded ("(6.1)", "(6.2)").
    equations: ClassVar[tuple[str, ...]] = ()

    @property
    def spec(self) -> Any:
        """The typed description of what this plant adds to the rigid robot, or None.

        :class:`~replearn.plants.flexible.FlexibleJoints`, a
        :class:`~replearn.model.constraints.Constraint`, or a
        :class:`~replearn.plants.contact.WallContact`: what a controller may know of it.
        """
        return None

    @property
    def force_axes(self) -> np.ndarray | None:
        """World direction of each measured force component, (m, 3), or None (no force)."""
        return None

    @property
    def simulates(self) -> str | None:
        """What this plant simulates that its robot's rigid model lacks (one phrase), or None.

        For a plant made outside Pinocchio's model (``--plant mujoco``): the run's header says
        it, so a user sees why its first trial differs from the default plant's.
        """
        return None

    @abstractmethod
    def initial_state(
        self, q0: np.ndarray, v0: np.ndarray, a0: np.ndarray | None = None
    ) -> np.ndarray:
        """The state on the desired motion's start: links at (q0, v0).

        ``a0``, the desired link acceleration at the start, lets a plant whose state holds
        more than the links (the motors of flexible joints) start on the desired motion
        too: the ILC reset x_k(0) = x_d(0). A rigid plant has no use for it.
        """

    @abstractmethod
    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """X' under the command u held constant."""

    @abstractmethod
    def measure(self, x: np.ndarray, u: np.ndarray) -> Measurement:
        """What the sensors read in state x while u is applied (u matters for a force)."""

    @abstractmethod
    def with_robot(self, robot: Robot) -> Plant:
        """The same plant around another rigid robot (e.g. carrying another payload)."""

    def project(self, x: np.ndarray) -> np.ndarray:
        """Put a state back on the plant's manifold after a step; nothing to do by default."""
        return x
