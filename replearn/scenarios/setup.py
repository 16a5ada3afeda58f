"""A scenario: the plant and what it is asked to do."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from replearn.errors import UnreachableError
from replearn.model.robot import Robot
from replearn.motion.reference import Reference
from replearn.motion.trajectory import Trajectory
from replearn.plants.base import Plant


@dataclass(frozen=True)
class Setup:
    """A plant and its reference.

    Attributes:
        plant: the true system.
        reference: the desired motion (of the links), and force where it presses.
    """

    plant: Plant
    reference: Reference

    @property
    def trajectory(self) -> Trajectory:
        """The desired motion."""
        return self.reference.trajectory

    @property
    def force(self) -> np.ndarray | None:
        """The desired force per sample, N, (steps + 1, m), or None."""
        return self.reference.force


T = TypeVar("T")


def size_by_reach(
    robot: Robot, q0: np.ndarray, point: np.ndarray, fraction: float, low: float, high: float
) -> float:
    """``fraction`` of the distance from the first joint to ``point`` (m), within [low, high].

    The default size of a path near ``point`` (a curve's radius, a line's length): our choice,
    so that a path fits a small arm and a large one alike.
    """
    base = robot.frame_position(q0, robot.joint_names[0])
    return float(np.clip(fraction * np.linalg.norm(np.asarray(point) - base), low, high))


def largest_that_fits(size: float, build: Callable[[float], T], halvings: int = 3) -> T:
    """``build(size)``, else ``build(size / 2)``, ... (``halvings`` times): the first that fits.

    A size does not fit when ``build`` raises :class:`UnreachableError`; any other error
    goes through at once.

    Raises:
        UnreachableError: no size fits; the last one's error, with the sizes tried.
    """
    last: UnreachableError | None = None
    for k in range(halvings + 1):
        try:
            return build(size / 2**k)
        except UnreachableError as exc:
            last = exc
    raise UnreachableError(f"from {size:g} down to {size / 2**halvings:g}: {last}")
