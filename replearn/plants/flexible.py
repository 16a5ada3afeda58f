"""Flexible joints around any rigid robot: the Spong model of the thesis's (6.1)-(6.2).

Each joint is an elastic gear (a harmonic drive, say) of stiffness K_i between a motor of
inertia J_i and the link. With q the link angles and theta the motor angles (the thesis's
q_1 and q_2)::

    M(q) q'' + C(q, q') q' + g(q) = K (theta - q)          (6.1)
    J theta'' + D theta' + K (theta - q) = u               (6.2)

(6.1)-(6.2) write ``+ K (q_1 - q_2) = 0`` on the link and ``- K (q_1 - q_2) = u`` on the
motor: the same signs. D is an optional viscous motor damping (our addition; the thesis has
none, D = 0 by default). The command u is the motor torque; link and motor positions and
velocities are measured.

As K grows, theta -> q and the two equations add up to the rigid robot with the motor
inertia on its diagonal, (M(q) + J) q'' + C q' + g = u (Pinocchio's ``armature``);
:meth:`FlexiblePlant.rigid_limit` is that robot.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from replearn.errors import ReplearnError
from replearn.model.gains import per_joint
from replearn.model.robot import Robot
from replearn.options import expand
from replearn.plants.base import Measurement, Plant

#: w dt above which a fixed-step integrator of the springs is split (RK4 is stable to ~2.8).
STABLE_STEP = 2.5

#: w dt of each part once split.
SUBSTEP_TARGET = 2.0


@dataclass(frozen=True)
class FlexibleJoints:
    """The joints' springs and motors, (6.1)-(6.2): a flexible plant's spec.

    What a controller may know of them is one of these too (a datasheet's values, or a
    case's estimates), with the same units.

    Attributes:
        stiffness: K per joint, N m/rad (N/m for a prismatic joint), > 0.
        motor_inertia: J per joint, reflected to the link side, kg m^2 (kg), > 0.
        damping: D per joint, N m s/rad, >= 0 (our addition; 0 in the thesis).
    """

    stiffness: np.ndarray
    motor_inertia: np.ndarray
    damping: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = np.asarray(self.stiffness, float).size
        object.__setattr__(self, "stiffness", per_joint(self.stiffness, n, "stiffness K"))
        J = per_joint(self.motor_inertia, n, "motor inertia J")
        object.__setattr__(self, "motor_inertia", J)
        D = np.zeros(n) if self.damping is None else self.damping
        object.__setattr__(self, "damping", per_joint(D, n, "motor damping D", allow_zero=True))


#: how a trial starts (see :class:`FlexiblePlant`).
STARTS = ("desired", "rest")


class FlexiblePlant(Plant):
    """A rigid robot whose joints are springs between motor and link, (6.1)-(6.2).

    State x = (q, theta, q', theta'): link positions, motor positions, then their
    velocities in the same order (positions first, as :class:`Plant` requires), 4 dof
    entries in all.

    Args:
        robot: the rigid robot (the link side).
        stiffness: K per joint, N m/rad (N/m for a prismatic joint), > 0.
        motor_inertia: J per joint, reflected to the link side, kg m^2 (kg), > 0.
        motor_damping: D per joint, N m s/rad, >= 0 (our addition; 0 in the thesis).
        start: 'desired' (default): each trial starts on the desired motion, motors
            included (the ILC reset x_k(0) = x_d(0)); 'rest': the motors turned ahead only
            for gravity and speed, so the link starts with q'' = 0 whatever q_d''(0) is.
    """

    def __init__(
        self,
        robot: Robot,
        stiffness: float | Sequence[float] | np.ndarray,
        motor_inertia: float | Sequence[float] | np.ndarray,
        motor_damping: float | Sequence[float] | np.ndarray = 0.0,
        start: str = "desired",
    ) -> None:
        if start not in STARTS:
            raise ReplearnError(f"start must be one of {', '.join(STARTS)}; got '{start}'.")
        self.start = start
        n = robot.dof
        self.robot = robot
        self.stiffness = per_joint(stiffness, n, "stiffness K")
        self.motor_inertia = per_joint(motor_inertia, n, "motor inertia J")
        self.motor_damping = per_joint(motor_damping, n, "motor damping D", allow_zero=True)
        self._n = n
        self._inv_J = 1.0 / self.motor_inertia
        self._damped = bool(np.any(self.motor_damping))
        # Bound once: derivative() is the hot path (4 calls per RK4 step), one ABA each.
        self._model, self._data = robot.model, robot.data
        self._cfg = robot.configuration
        self._fastest: float | None = None

    def __repr__(self) -> str:
        return (
            f"FlexiblePlant({self.robot.name!r}, K={self.stiffness.tolist()}, "
            f"J={self.motor_inertia.tolist()})"
        )

    kind = "flexible"
    equations = expand("(6.1)-(6.2)")

    @property
    def spec(self) -> FlexibleJoints:
        """K, J and D: what a datasheet would say (what a controller may know by default)."""
        return FlexibleJoints(self.stiffness, self.motor_inertia, self.motor_damping)

    def initial_state(
        self, q0: np.ndarray, v0: np.ndarray, a0: np.ndarray | None = None
    ) -> np.ndarray:
        """Link at (q0, v0), the motor turned ahead by the spring deflection the link needs.

        From the link equation of (6.1): theta0 = q0 + K^-1 (M(q0) a0 + C(q0, v0) v0 + g(q0)),
        so the link starts with the desired acceleration a0 (start 'desired'; a0 = 0 when
        not given, and always with start 'rest'): at rest on the desired start,
        theta0 = q0 + K^-1 g(q0). theta0' = v0 (the deflection's rate at the start, K^-1
        times the torque's rate, is left out).
        """
        q0 = np.asarray(q0, dtype=float)
        v0 = np.asarray(v0, dtype=float)
        a = np.zeros_like(q0) if a0 is None or self.start == "rest" else np.asarray(a0, float)
        deflection = self.robot.inverse_dynamics(q0, v0, a) / self.stiffness
        return np.concatenate([q0, q0 + deflection, v0, v0])

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(q', theta', q'', theta'') with q'' from one articulated-body pass."""
        n = self._n
        q, v = x[:n], x[2 * n : 3 * n]
        spring = self.stiffness * (x[n : 2 * n] - q)
        out = np.empty(4 * n)
        out[: 2 * n] = x[2 * n :]
        out[2 * n : 3 * n] = pin.aba(self._model, self._data, self._cfg(q), v, spring)
        if self._damped:
            out[3 * n :] = (u - spring - self.motor_damping * x[3 * n :]) * self._inv_J
        else:
            out[3 * n :] = (u - spring) * self._inv_J
        return out

    def measure(self, x: np.ndarray, u: np.ndarray) -> Measurement:
        """Link positions and velocities, motor positions and velocities."""
        n = self._n
        return Measurement(
            x[:n].copy(),
            x[2 * n : 3 * n].copy(),
            motor_q=x[n : 2 * n].copy(),
            motor_v=x[3 * n :].copy(),
        )

    def with_robot(self, robot: Robot) -> FlexiblePlant:
        """The same joints (K, J, D) around another rigid robot."""
        return FlexiblePlant(
            robot, self.stiffness, self.motor_inertia, self.motor_damping, self.start
        )

    def spring_torque(self, x: np.ndarray) -> np.ndarray:
        """K (theta - q), the torque the gears pass to the links, N m."""
        n = self._n
        return self.stiffness * (x[n : 2 * n] - x[:n])

    def rigid_limit(self) -> Robot:
        """The K -> infinity limit: the rigid robot with J added to its diagonal (armature)."""
        model = pin.Model(self.robot.model)
        model.armature = model.armature + self.motor_inertia
        return self.robot.copy_with(model, f"{self.robot.name} (rigid, J as armature)")

    def fastest_frequency(self, q: np.ndarray | None = None) -> float:
        """Highest natural frequency of the joints' springs at posture q, rad/s.

        The undamped modes of [M 0; 0 J] x'' + [K -K; -K K] x = 0 linearised at q (the
        reference posture by default). A fixed-step integrator needs this times dt to stay
        small (RK4: below about 2.8).
        """
        q = self.robot.reference if q is None else np.asarray(q, float)
        n = self._n
        M = self.robot.mass_matrix(q)
        inertia = np.zeros((2 * n, 2 * n))
        inertia[:n, :n] = M
        inertia[n:, n:] = np.diag(self.motor_inertia)
        K = np.diag(self.stiffness)
        spring = np.block([[K, -K], [-K, K]])
        w2 = np.linalg.eigvals(np.linalg.solve(inertia, spring)).real
        return float(np.sqrt(max(w2.max(), 0.0)))

    def substeps(self, dt: float) -> int:
        """How many equal steps the simulator splits a held command's dt into (1 usually).

        A fixed-step integrator is unstable once the stiffest spring mode times the step
        passes :data:`STABLE_STEP` (RK4's bound is about 2.8): the xArm7 with K = 3000 N m/rad
        and J = 0.05 kg m^2 has a 4688 rad/s mode from its light wrist, 4.7 at dt = 1 ms, and
        diverged within 10 ms under every law, PD alone included. Past that bound the step is
        split so that each part has w dt_part <= :data:`SUBSTEP_TARGET` (some room for the
        posture changing the mode along the motion); the command stays held over dt, so the
        controller still runs at dt. Plants within the bound are integrated as before.
        """
        if dt <= 0.0:
            return 1
        if self._fastest is None:
            self._fastest = self.fastest_frequency()
        wdt = self._fastest * dt
        return 1 if wdt <= STABLE_STEP else int(np.ceil(wdt / SUBSTEP_TARGET))
