"""A scenario: the plant and what it is asked to do."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replearn.plants.base import Plant
from replearn.reference import Reference
from replearn.trajectory import Trajectory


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
