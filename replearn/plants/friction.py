"""The rigid robot with the URDF's joint damping and Coulomb friction: ``--friction``.

M(q) q'' + C(q, q') q' + g(q) = u - D q' - F_c tanh(q' / v_s), with D and F_c the
``<dynamics damping friction>`` of each joint (Pinocchio's ``model.damping`` and
``model.friction``). The sign of the Coulomb term is smoothed over ``v_s`` (1e-3 rad/s by
default) so that a fixed-step integrator can pass through zero speed. A separate class so
that :class:`~replearn.plants.rigid.RigidPlant`'s hot path is unchanged when it is off; the
controller's model knows nothing of either term.

:class:`JointFriction` and :class:`JointFrictionPlant` give the forms identified on real arms
(``joint_friction``): viscous + Coulomb, and the sigmoid with offset of the Panda's
identified model, per joint; :data:`FRICTION_PRESETS` names published sets of values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from replearn.errors import ReplearnError
from replearn.model.robot import Robot
from replearn.plants.rigid import RigidPlant

#: the speed over which the Coulomb friction's sign is smoothed, rad/s.
STICTION_SPEED = 1e-3


def friction_torque(
    damping: np.ndarray, friction: np.ndarray, v: np.ndarray, stiction_speed: float
) -> np.ndarray:
    """D q' + F_c tanh(q' / v_s), N m: the joints' viscous and smoothed Coulomb friction."""
    return damping * v + friction * np.tanh(v / stiction_speed)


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
        loss = friction_torque(self.damping, self.friction, v, self.stiction_speed)
        out = np.empty(2 * n)
        out[:n] = v
        cfg = self._cfg
        out[n:] = pin.aba(self._model, self._data, q if cfg is None else cfg(q), v, u - loss)
        return out

    def with_robot(self, robot: Robot) -> FrictionPlant:
        """The same friction around another robot."""
        return FrictionPlant(robot, self.damping, self.friction, self.stiction_speed)


#: the default smoothing speed of ``coulomb`` friction's sign, rad/s (smaller needs a
#: smaller dt: the slope F_C / v_s over a wrist's inertia must stay well below 2.8 / dt).
COULOMB_SPEED = 0.05


@dataclass(frozen=True)
class JointFriction:
    """Joint friction of the forms identified on real arms, per joint (N m).

    tau_f = F_c / (1 + exp(-s (q' + o))) - F_c / (1 + exp(-s o)) + F_v q', the smooth
    sigmoid with offset of Gaz et al. (2019, the Panda's identified model) plus viscous
    friction; tau_f(0) = 0 and it tends to F_c (1 - sigma(s o)) and -F_c sigma(s o) as q'
    goes to +-infinity, levels of about F_c / 2. The viscous + Coulomb form
    F_v q' + F_C tanh(q' / v_s) is the same law with F_c = 2 F_C, s = 2 / v_s, o = 0
    (:meth:`coulomb`). The plant's equation is M q'' + C q' + g = u - tau_f.

    Attributes:
        amplitude: F_c per joint, N m.
        slope: s per joint, s/rad.
        offset: o per joint, rad/s.
        viscous: F_v per joint, N m s/rad.
        name: where the values come from, for messages.
    """

    amplitude: np.ndarray
    slope: np.ndarray
    offset: np.ndarray
    viscous: np.ndarray
    name: str = "joint friction"

    def __post_init__(self) -> None:
        arrays = [np.atleast_1d(np.asarray(a, float)) for a in self._values()]
        size = max(a.size for a in arrays)
        if any(a.size not in (1, size) for a in arrays):
            raise ReplearnError(
                f"{self.name}: F_c, s, offset and F_v take one value or one per joint each; "
                f"got {[a.size for a in arrays]}."
            )
        arrays = [np.broadcast_to(a, (size,)).copy() for a in arrays]
        amplitude, slope, offset, viscous = arrays
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise ReplearnError(f"{self.name}: every friction value must be finite.")
        if np.any(amplitude < 0) or np.any(viscous < 0) or np.any(slope <= 0):
            raise ReplearnError(
                f"{self.name}: F_c and F_v must be >= 0 and s > 0 (friction takes energy out)."
            )
        for key, value in zip(("amplitude", "slope", "offset", "viscous"), arrays, strict=True):
            object.__setattr__(self, key, value)

    def _values(self) -> tuple[np.ndarray, ...]:
        return (self.amplitude, self.slope, self.offset, self.viscous)

    @classmethod
    def coulomb(
        cls,
        coulomb: float | np.ndarray,
        viscous: float | np.ndarray = 0.0,
        speed: float | np.ndarray = COULOMB_SPEED,
        name: str = "viscous + Coulomb friction",
    ) -> JointFriction:
        """F_v q' + F_C tanh(q' / v_s): Coulomb level F_C (N m), its sign smoothed over v_s."""
        speed = np.asarray(speed, float)
        if np.any(~(speed > 0)):
            raise ReplearnError(f"{name}: the smoothing speed vs must be > 0 rad/s; got {speed}.")
        fc, fv = 2.0 * np.asarray(coulomb, float), np.asarray(viscous, float)
        return cls(fc, 2.0 / speed, np.zeros(1), fv, name)

    @property
    def dof(self) -> int:
        """Number of joints the values are for."""
        return int(self.amplitude.size)

    def for_joints(self, dof: int) -> JointFriction:
        """The same law with one value per joint of a ``dof``-joint robot.

        Raises:
            ReplearnError: per-joint values for another number of joints.
        """
        if self.dof == dof:
            return self
        if self.dof != 1:
            raise ReplearnError(
                f"{self.name} has values for {self.dof} joints; the robot has {dof}."
            )
        fc, s, o, fv = (np.full(dof, a[0]) for a in self._values())
        return JointFriction(fc, s, o, fv, self.name)

    def levels(self) -> tuple[np.ndarray, np.ndarray]:
        """The Coulomb levels at high speed, (forward, backward) magnitudes, N m."""
        at_zero = _sigmoid(self.slope * self.offset)
        return self.amplitude * (1.0 - at_zero), self.amplitude * at_zero

    def torque(self, v: np.ndarray) -> np.ndarray:
        """tau_f(q') (N m) at joint speeds ``v`` (rad/s), (dof,) or (..., dof)."""
        s, o = self.slope, self.offset
        return self.amplitude * (_sigmoid(s * (v + o)) - _sigmoid(s * o)) + self.viscous * v


def _sigmoid(x: np.ndarray) -> np.ndarray:
    """1 / (1 + exp(-x)), written with tanh so that it cannot overflow."""
    return 0.5 * (1.0 + np.tanh(0.5 * x))


#: Gaz, Cognetti, Oliva, Robuffo Giordano, De Luca, "Dynamic identification of the Franka
#: Emika Panda robot with retrieval of feasible parameters using penalty-based
#: optimization", IEEE RA-L 2019: the identified (phi_1, phi_2, phi_3) of joints 1-7, as
#: the authors' published model (get_FrictionTorque.m) has them; no viscous term.
PANDA_FRICTION = JointFriction(
    amplitude=np.array([0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489]),
    slope=np.array([5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336]),
    offset=np.array([0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526]),
    viscous=np.zeros(7),
    name="the Panda's identified friction (Gaz et al. 2019)",
)

#: the named friction presets of ``joint_friction``.
FRICTION_PRESETS = {"panda": PANDA_FRICTION}


class JointFrictionPlant(RigidPlant):
    """A rigid plant with a :class:`JointFriction` at its joints: M q'' + C q' + g = u - tau_f."""

    def __init__(self, robot: Robot, friction: JointFriction) -> None:
        super().__init__(robot)
        self.friction = friction.for_joints(robot.dof)

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(q', q'') with the joint friction taken from the command."""
        n = self._n
        q, v = x[:n], x[n:]
        out = np.empty(2 * n)
        out[:n] = v
        cfg = self._cfg
        tau = u - self.friction.torque(v)
        out[n:] = pin.aba(self._model, self._data, q if cfg is None else cfg(q), v, tau)
        return out

    def with_robot(self, robot: Robot) -> JointFrictionPlant:
        """The same friction around another robot."""
        return JointFrictionPlant(robot, self.friction)
