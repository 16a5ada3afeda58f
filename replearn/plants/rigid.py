"""The rigid robot of (4.1): M(q) q'' + C(q, q') q' + g(q) = u."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from replearn.model.robot import Robot
from replearn.options import expand
from replearn.plants.base import Measurement, Plant

#: the frame convention of the plant's ABA: Pinocchio's default, LOCAL, with which every
#: reproduced figure was measured. pin.abaInParallel computes the WORLD one, equal within
#: rounding (~1e-11 rad/s^2), which the thesis's neural case (ch. 8) amplifies into other
#: printed figures; so a batch is bit for bit its single runs with the pin.aba loop, and
#: abaInParallel is --fast-dynamics (docs/readings.md, replearn.runs.batch).
CONVENTION = pin.Convention.LOCAL


class RigidPlant(Plant):
    """A rigid serial robot driven by joint torques; it measures q and q'."""

    equations = expand("(4.1)")

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self._n = robot.dof
        # Bound once: the derivative is the hot path of every trial (4 calls per RK4 step).
        self._model, self._data = robot.model, robot.data
        # Our coordinates are Pinocchio's unless a continuous joint is stored as (cos, sin).
        self._cfg = robot.configuration if robot.model.nq != robot.dof else None

    def initial_state(
        self, q0: np.ndarray, v0: np.ndarray, a0: np.ndarray | None = None
    ) -> np.ndarray:
        """X = (q, q')."""
        return np.concatenate([q0, v0]).astype(float)

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(q', q'') with q'' from the articulated body algorithm."""
        n = self._n
        q, v = x[:n], x[n:]
        out = np.empty(2 * n)
        out[:n] = v
        cfg = self._cfg
        out[n:] = pin.aba(
            self._model, self._data, q if cfg is None else cfg(q), v, u, CONVENTION
        )
        return out

    def measure(self, x: np.ndarray, u: np.ndarray) -> Measurement:
        """Link positions and velocities."""
        n = self._n
        return Measurement(x[:n].copy(), x[n:].copy())

    def with_robot(self, robot: Robot) -> RigidPlant:
        """The same plant around another robot."""
        return RigidPlant(robot)
