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

import warnings
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from replearn.errors import ReplearnError, ReplearnWarning
from replearn.gains import per_joint
from replearn.plants.base import Measurement, Plant
from replearn.robot import Robot

#: motor inertia when ``--flexible K`` gives none, as a fraction of the link inertia the joint
#: sees at the robot's reference posture (our choice; the ch. 6 link has J / I = 0.13, and a
#: geared motor's reflected inertia is usually of the order of its link's).
DEFAULT_MOTOR_INERTIA_FRACTION = 0.5

#: RK4 is stable for oscillations of frequency w while w dt < 2.8; we warn above this.
_RK4_LIMIT = 2.5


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

    def __repr__(self) -> str:
        return (
            f"FlexiblePlant({self.robot.name!r}, K={self.stiffness.tolist()}, "
            f"J={self.motor_inertia.tolist()})"
        )

    @property
    def kind(self) -> str:
        """'flexible'."""
        return "flexible"

    @property
    def info(self) -> dict[str, list[float]]:
        """K and J as a controller's ``Task.info`` takes them: what a datasheet would say.

        ``{"stiffness": K (N m/rad), "motor_inertia": J (kg m^2)}``, lists per joint.
        """
        return {
            "stiffness": self.stiffness.tolist(),
            "motor_inertia": self.motor_inertia.tolist(),
        }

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


def default_motor_inertia(robot: Robot) -> np.ndarray:
    """J when none is given: :data:`DEFAULT_MOTOR_INERTIA_FRACTION` of diag M(reference).

    Our choice, not the thesis's; kg m^2 per joint.
    """
    diag = np.diag(robot.mass_matrix(robot.reference))
    return DEFAULT_MOTOR_INERTIA_FRACTION * np.maximum(diag, 1e-6)


def parse_flexible(text: str, dof: int) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Stiffness, motor inertia (None if not given) and damping from ``--flexible`` text.

    Syntax: ``K``, ``K,J`` or ``K,J,D``, each field one number for every joint or one per
    joint separated by ``:`` (``K1:K2:...,J1:J2:...``). K in N m/rad, J in kg m^2, D in
    N m s/rad. Examples: ``1000``, ``50,0.004``, ``1e4:1e4:5e3,0.3:0.3:0.1``.

    Raises:
        ReplearnError: anything else, with an example of what is expected.
    """
    example = (
        "--flexible takes K[,J[,D]]: stiffness N m/rad, motor inertia kg m^2, motor damping "
        "N m s/rad, each one number or one per joint separated by ':' (e.g. 1000, 50,0.004 "
        "or 1e4:5e3,0.3:0.1)"
    )
    fields = [f.strip() for f in str(text).split(",")]
    if not 1 <= len(fields) <= 3 or any(not f for f in fields):
        raise ReplearnError(f"{example}; got '{text}'.")
    names = ("stiffness K", "motor inertia J", "motor damping D")
    values = []
    for name, field in zip(names, fields, strict=False):
        try:
            numbers = [float(p) for p in field.split(":")]
        except ValueError:
            raise ReplearnError(f"{example}; '{field}' is not a number.") from None
        if len(numbers) not in (1, dof):
            raise ReplearnError(
                f"{example}; {name} has {len(numbers)} values but the robot has {dof} joints."
            )
        arr = np.full(dof, numbers[0]) if len(numbers) == 1 else np.array(numbers)
        damping_field = name.startswith("motor damping")
        if not np.all(np.isfinite(arr)) or np.any(arr < 0 if damping_field else arr <= 0):
            sign = ">= 0" if damping_field else "> 0"
            raise ReplearnError(f"{example}; {name} must be finite and {sign}, got '{field}'.")
        values.append(arr)
    stiffness = values[0]
    inertia = values[1] if len(values) > 1 else None
    damping = values[2] if len(values) > 2 else np.zeros(dof)
    return stiffness, inertia, damping


def plant_from_option(robot: Robot, text: str) -> FlexiblePlant:
    """The plant of ``replearn run ROBOT --flexible K[,J[,D]]`` (syntax: :func:`parse_flexible`).

    Without J, each motor gets :func:`default_motor_inertia`. Warns (ReplearnWarning) when the
    springs are too stiff for RK4 at the default 1 ms step.
    """
    stiffness, inertia, damping = parse_flexible(text, robot.dof)
    if inertia is None:
        inertia = default_motor_inertia(robot)
    plant = FlexiblePlant(robot, stiffness, inertia, damping)
    w = plant.fastest_frequency()
    if w * 1e-3 > _RK4_LIMIT:
        warnings.warn(
            f"the stiffest joint mode of {robot.name} is {w:.0f} rad/s: RK4 at dt = 1 ms is "
            f"unstable above {_RK4_LIMIT / 1e-3:.0f} rad/s. Use --dt {_RK4_LIMIT / w:.1e} or "
            "less, a lower K or a larger J.",
            ReplearnWarning,
            stacklevel=2,
        )
    return plant
