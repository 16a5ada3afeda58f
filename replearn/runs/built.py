"""What a RunConfig makes before its first trial: :class:`Built` (``replearn.runs.api.build``)."""

from __future__ import annotations

import dataclasses

from replearn.controllers.base import Controller
from replearn.model.robot import Robot
from replearn.motion.reference import Reference
from replearn.motion.trajectory import Trajectory
from replearn.plants.base import Plant

__all__ = ["Built"]


@dataclasses.dataclass
class Built:
    """What a RunConfig makes before its first trial (:func:`build`)."""

    plant: Plant
    law: Controller
    reference: Reference
    nominal: Robot
    true_robot: Robot
    notes: str | None = None
    known_delay: int = 0

    @property
    def trajectory(self) -> Trajectory:
        """The desired motion of the links."""
        return self.reference.trajectory

    @property
    def told(self) -> Reference:
        """The reference the law is given: ``reference`` ``known_delay`` samples late."""
        return self.reference.delayed(self.known_delay)
