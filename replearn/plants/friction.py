"""The rigid robot with the URDF's joint damping and Coulomb friction: ``--friction``.

M(q) q'' + C(q, q') q' + g(q) = u - D q' - F_c tanh(q' / v_s), with D and F_c the
``<dynamics damping friction>`` of each joint (Pinocchio's ``model.damping`` and
``model.friction``). The sign of the Coulomb term is smoothed over ``v_s`` (1e-3 rad/s by
default) so that a fixed-step integrator can pass through zero speed. A separate class so
that :class:`~replearn.plants.rigid.RigidPlant`'s hot path is unchanged when it is off; the
controller's model knows nothing of either term.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from replearn.model.robot import Robot
from replearn.plants.rigid import RigidPlant

#: the speed over which the Coulomb friction's sign is smoothed, rad/s.
STICTION_SPEED = 1e-3


class FrictionPlant(RigidPlant):
    """A rigid plant with viscous damping and (smoothed) Coulomb friction at every joint."""

    def __init__(
        self,
        robot: Robot,
        damping: np.ndarray | None = None,
        friction: np.ndarray | None = None,
        stiction_speed: float = STICTION_SPEED,
    ) -> None:
        super().__init__(robot)
        self.damping = np.array(robot.model.damping if damping is None else damping, float)
        self.friction = np.array(robot.model.friction if friction is None else friction, float)
        self.stiction_speed = float(stiction_speed)

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(q', q'') with the joint friction taken from the command."""
        n = self._n
        q, v = x[:n], x[n:]
        loss = self.damping * v + self.friction * np.tanh(v / self.stiction_speed)
        out = np.empty(2 * n)
        out[:n] = v
        cfg = self._cfg
        out[n:] = pin.aba(self._model, self._data, q if cfg is None else cfg(q), v, u - loss)
        return out

    def with_robot(self, robot: Robot) -> FrictionPlant:
        """The same friction around another robot."""
        return FrictionPlant(robot, self.damping, self.friction, self.stiction_speed)
