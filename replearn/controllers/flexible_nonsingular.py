"""Flexible joints with K, J and the link model known: the non-singular law (6.16)-(6.33).

Readings of the thesis, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.flexible_nonsingular).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.controllers.flexible_common import (
    FlexibleOptions,
    check_motor_measured,
    joint_knowledge,
    link_torque,
    motor_loop_gain,
    sliding_errors,
)
from replearn.model.gains import per_joint
from replearn.options import Gain, expand, joints, number
from replearn.plants.base import Measurement
from replearn.plants.flexible import FlexiblePlant

#: |r_eps| below this (rad/s) counts as the r_eps = 0 branch of (6.25).
ZERO_R = 1e-12


class SlidingWindow:
    """int_{t-delta}^{t} |r1| per joint over the last samples (6.19)-(6.20), and its rate.

    Rectangles of width dt over the samples up to now (the current one included, so that
    eps is non-zero as soon as r1 is).
    """

    def __init__(self, samples: int, dof: int, dt: float) -> None:
        self.samples, self.dt = samples, dt
        self._buffer = np.zeros((samples, dof))
        self._sum = np.zeros(dof)
        self._count = 0

    def push(self, abs_r1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Add |r1(t)|; return (the integral, its time derivative (6.23))."""
        k = self._count % self.samples
        leaving = self._buffer[k] if self._count >= self.samples else 0.0
        rate = abs_r1 - leaving  # the t > delta term of (6.23): |r1(t)| - |r1(t - delta)|
        self._sum += rate
        self._buffer[k] = abs_r1
        self._count += 1
        return self._sum * self.dt, rate


class Signals(NamedTuple):
    """The errors of one sample (rad, rad/s, rad/s^2), see docs/readings.md."""

    r1: np.ndarray
    v1: np.ndarray
    a1: np.ndarray
    r_eps: np.ndarray
    a_eps: np.ndarray
    deflection: np.ndarray  # q - theta, the thesis's q_bar (6.11)


@dataclass(frozen=True)
class FlexibleNonsingularOptions(FlexibleOptions):
    """The motor error gain and the eps term of the non-singular law (the thesis's ch. 6 values)."""

    owner = "controller 'flexible-nonsingular'"

    lambda2: Gain = joints(
        1.5, unit="1/s", help="motor error gain lambda2 of r2 = theta' - v2 (the thesis's 1.5; "
        "0 for motor velocity feedback only, its note b)", equation="(6.4)", low=0.0,
        low_open=False,
    )  # fmt: skip
    alpha: Gain = joints(
        10.0, unit="1/s", help="eps gain alpha (the thesis's 10)", equation="(6.19)"
    )
    delta: float = number(
        0.08, unit="s", help="the eps window (the thesis's 80 samples of 1 ms)",
        equation="(6.20)", low=0.0, low_open=True,
    )  # fmt: skip


class FlexibleNonsingular(Controller):
    """The non-singular law (6.29) with du of (6.25): K, J and the link model known.

    Options: :class:`FlexibleNonsingularOptions` (K and J by default from
    the plant's :class:`~replearn.plants.flexible.FlexibleJoints` in ``Task.plant``).
    """

    name = "flexible-nonsingular"
    summary = "flexible joints, K and J known: non-singular law with eps (6.16)-(6.25), (6.29)"
    plants = (FlexiblePlant,)
    plant_reason = "it commands the motors of flexible joints (6.1)-(6.2)"
    equations = expand("(6.1)-(6.4)", "(6.16)-(6.33)")
    Options = FlexibleNonsingularOptions
    options: FlexibleNonsingularOptions

    def reset(self, task: Task) -> None:
        """Resolve K, J and the gains."""
        super().reset(task)
        n, dt, o = task.model.dof, task.dt, self.options
        self.stiffness, self.motor_inertia = joint_knowledge(
            task, o.stiffness, o.motor_inertia, self.name
        )
        self.kd = motor_loop_gain(o.kd, self.motor_inertia, dt)
        self.lambda1 = per_joint(o.lambda1, n, "lambda1")
        self.lambda2 = per_joint(o.lambda2, n, "lambda2", allow_zero=True)
        self.alpha = per_joint(o.alpha, n, "alpha")
        self.window_samples = max(1, int(round(o.delta / dt)))
        self._traj = task.trajectory

    def start_trial(self, index: int) -> None:
        """Empty the eps window: (6.20) starts at t = 0 in every trial."""
        self._window = SlidingWindow(self.window_samples, self.task.model.dof, self.task.dt)

    def signals(self, i: int, y: Measurement) -> Signals:
        """r1, v1, v1', r_eps and v_eps' at sample i, (6.3)-(6.4), (6.16)-(6.23)."""
        check_motor_measured(y, self.name)
        v1, a1, r1, a2, r2 = sliding_errors(self._traj, i, y, self.lambda1, self.lambda2)
        integral, rate = self._window.push(np.abs(r1))
        sign = np.where(r2 >= 0, 1.0, -1.0)  # (6.21)
        eps = self.alpha * sign * integral
        eps_rate = self.alpha * sign * rate
        return Signals(r1, v1, a1, r2 + eps, a2 - eps_rate, y.q - y.motor_q)

    @staticmethod
    def correction(s: Signals, link_and_spring: np.ndarray) -> np.ndarray:
        """Du of (6.25): r1_i [K_i qbar_i + Y1_i theta1] / r_eps_i, 0 where r_eps_i = 0."""
        safe = np.abs(s.r_eps) > ZERO_R
        return np.where(safe, s.r1 * link_and_spring / np.where(safe, s.r_eps, 1.0), 0.0)

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """(6.29): feedback -Kd r_eps + du; feedforward J v_eps' - K (q - theta)."""
        s = self.signals(i, y)
        spring = self.stiffness * s.deflection
        link = link_torque(self.task.model, y.q, y.v, s.v1, s.a1)
        du = self.correction(s, spring + link)
        return -self.kd * s.r_eps + du, self.motor_inertia * s.a_eps - spring
