"""Flexible joints with unknown link parameters, J and K: the adaptive law (6.34)-(6.45).

Readings of the thesis, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.flexible_adaptive).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from replearn.controllers.base import Task
from replearn.controllers.flexible_common import link_regressor
from replearn.controllers.flexible_nonsingular import (
    FlexibleNonsingular,
    FlexibleNonsingularOptions,
    Signals,
)
from replearn.core.trial import LawRecord, Trial
from replearn.errors import ReplearnError
from replearn.model.gains import per_joint
from replearn.model.robot import Robot
from replearn.motion.trajectory import Trajectory
from replearn.options import Gain, expand, joints, number, switch, word
from replearn.plants.base import Measurement
from replearn.plants.flexible import FlexiblePlant

#: at most this many link estimates are named one by one in a trial's summary.
NAMED_IN_SUMMARY = 12

#: Pinocchio's order of the 10 inertial parameters of a body (Robot.parameters).
PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


def parameter_names(robot: Robot) -> list[str]:
    """'<joint>.<parameter>' for every entry of ``robot.parameters``, e.g. 'joint1.Izz'."""
    return [f"{joint}.{p}" for joint in robot.joint_names for p in PARAMETER_NAMES]


def select_parameters(robot: Robot, parameters: str | Sequence[str]) -> np.ndarray:
    """Indices into ``robot.parameters`` of the estimated theta1: 'all' or names.

    Names as :func:`parameter_names` gives them, in a sequence or one string separated by
    commas or colons ('joint1.Izz,joint1.mcx').

    Raises:
        ReplearnError: an unknown name (with the known ones).
    """
    names = parameter_names(robot)
    if isinstance(parameters, str):
        if parameters == "all":
            return np.arange(len(names))
        parameters = [p.strip() for p in parameters.replace(":", ",").split(",") if p.strip()]
    unknown = [p for p in parameters if p not in names]
    if unknown or not parameters:
        raise ReplearnError(
            f"unknown link parameter(s) {', '.join(unknown) or '(none given)'}: give 'all' or "
            f"names <joint>.<{'|'.join(PARAMETER_NAMES)}> of joints {', '.join(robot.joint_names)}"
            " (e.g. joint1.Izz,joint1.mcx)."
        )
    return np.array([names.index(p) for p in parameters])


def parameter_scales(robot: Robot) -> np.ndarray:
    """A size per inertial parameter of ``robot``, to scale the default adaptation gains.

    Per body: its mass for 'm', mass times the reach (distance from the joint to the end
    of the chain's next joint, or to the centre of mass) for the first moments, and the
    largest principal inertia about the joint for the inertias. Zero-valued parameters then
    get the size of their kind instead of 0.
    """
    scales = []
    for i in range(1, robot.model.njoints):
        inertia = robot.model.inertias[i]
        m = max(inertia.mass, 1e-6)
        reach = max(float(np.linalg.norm(inertia.lever)), 0.05)
        for child in range(i + 1, robot.model.njoints):
            if robot.model.parents[child] == i:
                reach = max(
                    reach, float(np.linalg.norm(robot.model.jointPlacements[child].translation))
                )
        big = max(float(np.linalg.eigvalsh(inertia.inertia).max()) + m * reach**2, 1e-8)
        scales.extend([m, m * reach, m * reach, m * reach] + [big] * 6)
    return np.array(scales)


def default_gammas(
    model: Robot,
    trajectory: Trajectory,
    free: np.ndarray,
    motor_inertia: np.ndarray,
    stiffness: np.ndarray,
    adaptation: float,
    samples: int = 50,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gamma1, Gamma2, Gamma3 of (6.40) that need no tuning (our choice, not the thesis's).

    A parameter of size theta that adds a torque of typical size tau moves, under
    theta^' = -Gamma Y' r, at a relative rate Gamma tau |r| / theta^2. So Gamma = adaptation
    theta^2 / tau gives every estimate the same relative rate, ``adaptation`` per second for
    each rad/s of r. tau is the RMS over the desired motion (``samples`` points) of: the
    parameter's column of Y1 times its size (link parameters, sizes from
    :func:`parameter_scales`), J q_d'' (motor inertia), the link torque (stiffness, whose
    spring carries it). Floors of 1e-3 of the largest link torque keep unexcited parameters
    from getting huge gains.
    """
    idx = np.unique(np.linspace(0, trajectory.steps, samples).round().astype(int))
    q, v, a = trajectory.q[idx], trajectory.v[idx], trajectory.a[idx]
    Y = np.array([model.regressor(q[k], v[k], a[k]) for k in range(idx.size)])
    scale = parameter_scales(model)
    tau_link = np.sqrt(np.mean(np.einsum("kij,j->ki", Y, model.parameters) ** 2, axis=0))
    floor = max(1e-3 * float(tau_link.max()), 1e-9)
    tau1 = np.sqrt(np.mean(np.sum(Y**2, axis=1), axis=0)) * scale
    tau2 = np.sqrt(np.mean((motor_inertia * a) ** 2, axis=0))
    gamma1 = adaptation * scale[free] ** 2 / np.maximum(tau1[free], floor)
    gamma2 = adaptation * motor_inertia**2 / np.maximum(tau2, floor)
    gamma3 = adaptation * stiffness**2 / np.maximum(tau_link, floor)
    return gamma1, gamma2, gamma3


#: what the adaptive law's motor loop tracks (see :class:`FlexibleAdaptive`).
MOTOR_REFERENCES = ("link", "deflected")


@dataclass(frozen=True)
class Estimates:
    """The flexible law's estimates over one trial, one row per sample.

    Attributes:
        names: the link parameters of ``theta1`` ("joint1.Izz", ...).
        theta1: the link parameters, (samples, p).
        J: the motor inertias, (samples, dof), kg m^2.
        K: the joint stiffnesses, (samples, dof), N m/rad.
    """

    names: tuple[str, ...]
    theta1: np.ndarray
    J: np.ndarray
    K: np.ndarray


@dataclass
class EstimatesRecord(LawRecord):
    """What the adaptive flexible-joint law records of a trial: its :class:`Estimates`."""

    estimates: Estimates = field(
        default_factory=lambda: Estimates((), np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0)))
    )


def estimates_of(trial: Trial) -> Estimates:
    """The estimates the adaptive flexible-joint law recorded of ``trial``.

    Raises:
        ReplearnError: the trial was not run by that law.
    """
    record = trial.record
    if not isinstance(record, EstimatesRecord):
        raise ReplearnError(
            f"trial {trial.index} holds no estimates: it was not run by flexible-adaptive."
        )
    return record.estimates


@dataclass(frozen=True)
class FlexibleAdaptiveOptions(FlexibleNonsingularOptions):
    """The non-singular law's options, the adaptation gains (6.40) and what is estimated.

    ``stiffness`` and ``motor_inertia`` are the initial estimates of K and J; ``kd`` comes
    from the initial J estimate by default.
    """

    owner = "controller 'flexible-adaptive'"

    gamma1: Gain | None = joints(
        None, unit="theta1^2 / (N m rad)", help="Gamma1 for the link parameters: one value "
        "per estimated parameter or one for all", equation="(6.40)", auto="default_gammas()",
    )  # fmt: skip
    gamma2: Gain | None = joints(
        None, unit="kg^2 m^4 / (N m rad)", help="Gamma2 per joint, for J", equation="(6.40)",
        auto="default_gammas()",
    )  # fmt: skip
    gamma3: Gain | None = joints(
        None, unit="N m / rad^3", help="Gamma3 per joint, for K", equation="(6.40)",
        auto="default_gammas()",
    )  # fmt: skip
    adaptation: float = number(
        1.0, unit="1/rad", help="relative rate of the default gammas (the thesis's ch. 6 "
        "gains are 73, 21, 7 and 1.0 in these units; 1 is its most cautious)",
        equation="(6.40)", low=0.0, low_open=True,
    )  # fmt: skip
    parameters: str = word(
        "all", help="which link parameters theta1 holds: 'all' or names such as "
        "'joint1.Izz,joint1.mcx' (parameter_names())", equation="(6.6)",
    )  # fmt: skip
    carry_estimates: bool = switch(
        False, help="start trial k + 1 from the estimates at the end of trial k (ours)"
    )
    motor_reference: str = word(
        "deflected", MOTOR_REFERENCES, help="what the motor loop tracks: the motor angle "
        "that holds the link on q_d with the trial's starting estimates, q_d + K^-1 Y1 "
        "theta1 (ours, the default), or q_d itself ('link', the thesis's)",
        equation="(6.4)",
    )  # fmt: skip

    def __post_init__(self) -> None:
        """Names given as a sequence are kept as one string separated by commas."""
        if not isinstance(self.parameters, str) and isinstance(self.parameters, Sequence):
            object.__setattr__(self, "parameters", ",".join(str(p) for p in self.parameters))
        super().__post_init__()


class FlexibleAdaptive(FlexibleNonsingular):
    """The adaptive law (6.38)-(6.40): estimates theta1 (link), J and K while it runs.

    Initial estimates: theta1 from the nominal model (``task.model``), J and K from the
    options or ``Task.plant`` (:func:`~replearn.controllers.flexible_common.joint_knowledge`).

    Options: :class:`FlexibleAdaptiveOptions`. The default ``adaptation`` is 1 (our choice),
    the thesis's most cautious, because larger rates make the estimates drift faster (the
    law has no term that stops a drift). ``motor_reference``, what the motor loop (6.4)
    tracks: 'deflected' (ours, the default): the motor angle that holds the link on q_d
    with the estimates the trial starts with, q_d + K^-1 Y1(q_d, q_d', q_d'') theta1 (the
    link equation of (6.1)), so that better estimates carried over from the last trial
    track better. 'link' (the thesis's, what ``replearn reproduce ch6`` runs): q_d, so the
    motor reaches q_d and the link stays short by the spring's deflection (the
    contradiction the thesis notes after Theorem 6.1); there the carried estimates are not
    rewarded and the error can grow across trials (measured: docs/readings.md).
    """

    name = "flexible-adaptive"
    summary = "flexible joints, adaptive: estimates link parameters, J and K (6.34)-(6.40)"
    plants = (FlexiblePlant,)
    plant_reason = "it commands the motors of flexible joints (6.1)-(6.2)"

    equations = expand("(6.34)-(6.45)")
    Options = FlexibleAdaptiveOptions
    options: FlexibleAdaptiveOptions

    def __init__(self, options: FlexibleAdaptiveOptions | None = None, **values: Any) -> None:
        """The options (see :class:`~replearn.controllers.base.Controller`)."""
        super().__init__(options, **values)
        self._target: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def reset(self, task: Task) -> None:
        """Resolve gains, the estimated parameters and their initial values."""
        super().reset(task)
        model, o = task.model, self.options
        self.free = select_parameters(model, o.parameters)
        self.names = [parameter_names(model)[j] for j in self.free]
        self.theta1_nominal = model.parameters
        self.initial = (
            self.theta1_nominal[self.free].copy(),
            self.motor_inertia.copy(),
            self.stiffness.copy(),
        )
        n, p = model.dof, self.free.size
        g1, g2, g3 = default_gammas(
            model, task.trajectory, self.free, self.initial[1], self.initial[2], o.adaptation
        )
        self.gamma1 = g1 if o.gamma1 is None else per_joint(o.gamma1, p, "gamma1")
        self.gamma2 = g2 if o.gamma2 is None else per_joint(o.gamma2, n, "gamma2")
        self.gamma3 = g3 if o.gamma3 is None else per_joint(o.gamma3, n, "gamma3")
        self.estimates = tuple(x.copy() for x in self.initial)

    def start_trial(self, index: int) -> None:
        """Reset the eps window; start from the initial estimates unless carrying them over."""
        super().start_trial(index)
        if index == 1 or not self.options.carry_estimates:
            self.estimates = tuple(x.copy() for x in self.initial)
        self.trial_start = tuple(x.copy() for x in self.estimates)
        deflected = self.options.motor_reference == "deflected"
        self._target = self.deflection_target() if deflected else None
        steps = self.task.trajectory.steps
        self._history = (
            np.empty((steps + 1, self.free.size)),
            np.empty((steps + 1, self.task.model.dof)),
            np.empty((steps + 1, self.task.model.dof)),
        )
        self._steps = 0

    def deflection_target(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """d = K^-1 Y1(q_d, q_d', q_d'') theta1 along the motion and its first two rates.

        With the estimates at the start of the trial: the spring deflection that holds the
        link on q_d, in rad, rad/s, rad/s^2, each (steps + 1, dof).
        """
        tr, model = self.task.trajectory, self.task.model
        theta = self.theta1_nominal.copy()
        theta[self.free] = self.estimates[0]
        torque = np.array(
            [
                link_regressor(model, q, v, v, a) @ theta
                for q, v, a in zip(tr.q, tr.v, tr.a, strict=True)
            ]
        )
        d = torque / self.estimates[2]
        rate = np.gradient(d, tr.dt, axis=0)
        return d, rate, np.gradient(rate, tr.dt, axis=0)

    def signals(self, i: int, y: Measurement) -> Signals:
        """As (6.3)-(6.23), with the motor measured against q_d + d where the target is deflected.

        Shifting the motor's theta, theta' by d, d' makes (6.4) track q_d + d; v_eps' gains
        d''; the spring's deflection stays the measured q - theta.
        """
        if self._target is None:
            return super().signals(i, y)
        d, rate, acc = (x[i] for x in self._target)
        s = super().signals(i, y._replace(motor_q=y.motor_q - d, motor_v=y.motor_v - rate))
        return s._replace(a_eps=s.a_eps + acc, deflection=y.q - y.motor_q)

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """(6.38)-(6.39) with the current estimates, then one Euler step of (6.40)."""
        s = self.signals(i, y)
        theta1, J, K = self.estimates
        for store, value in zip(self._history, self.estimates, strict=True):
            store[i] = value
        self._steps = i + 1
        Y1 = link_regressor(self.task.model, y.q, y.v, s.v1, s.a1)
        theta = self.theta1_nominal.copy()
        theta[self.free] = theta1
        spring = K * s.deflection  # Y3 theta3^
        du = self.correction(s, spring + Y1 @ theta)
        u_fb = -self.kd * s.r_eps + du
        u_ff = J * s.a_eps - spring  # Y2 theta2^ - Y3 theta3^
        dt = self.task.dt
        self.estimates = (
            theta1 - dt * self.gamma1 * (Y1[:, self.free].T @ s.r1),
            J - dt * self.gamma2 * s.a_eps * s.r_eps,
            K - dt * self.gamma3 * s.deflection * (s.r1 - s.r_eps),
        )
        return u_fb, u_ff

    def record(self) -> EstimatesRecord:
        """Estimates over the trial and at its end.

        ``estimates``: :class:`Estimates` over the trial. ``figures`` (the trial's JSON entry):
        ``estimate_J``, ``estimate_K`` per joint at the end, ``estimate_theta1_change``
        (|theta1^ - theta1^(0)| / |theta1^(0)|), ``estimates_carried`` (the trial began from
        the last one's), and ``estimate_<joint>.<parameter>`` when there are few parameters.
        """
        k = self._steps
        for store, value in zip(self._history, self.estimates, strict=True):
            store[k] = value
        theta1, J, K = (h[: k + 1].copy() for h in self._history)
        end = self.estimates
        start = self.trial_start
        size = max(float(np.linalg.norm(self.initial[0])), 1e-12)
        drift = float(np.linalg.norm(end[0] - self.initial[0])) / size
        summary: dict[str, Any] = {
            "estimate_J": end[1].tolist(),
            "estimate_K": end[2].tolist(),
            "estimate_theta1_change": drift,
            "estimates_carried": bool(
                self.options.carry_estimates and not _same(start, self.initial)
            ),
        }
        if len(self.names) <= NAMED_IN_SUMMARY:
            summary.update(
                {f"estimate_{n}": float(v) for n, v in zip(self.names, end[0], strict=True)}
            )
        return EstimatesRecord(
            figures=summary, estimates=Estimates(tuple(self.names), theta1, J, K)
        )


def _same(a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...]) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
