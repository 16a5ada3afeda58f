"""Flexible joints, the first law of ch. 6 (6.13)-(6.14): singular where r2 = 0 (reference).

With lambda1 = lambda2 = lambda (as (6.10) requires), V = r1' M r1 / 2 + r2' J r2 / 2 of
(6.8) has (6.12) V' = -qbar' lambda K qbar - qbar'' K qbar' - qbar'' K (qbar - qbar')
+ r2' (u - J v2') - r1' Y1 theta1, with qbar = q - theta (6.11). The law (6.13)
u = -Kd r2 + J v2' + du with r2' du = r1' Y1 theta1 + qbar'' K (qbar - qbar') (6.14) makes
V' = -qbar' lambda K qbar - qbar'' K qbar' - r2' Kd r2 (6.15).

(6.14) fixes only r2' du; we take its smallest solution du = r2 s / |r2|^2 (our choice; the
thesis does not say which). It is unbounded as r2 -> 0 while s is not 0: the control
singularity that the thesis's Case 2 removes. Where |r2|^2 is exactly 0 we apply du = 0.
(6.15) prints K_p for the K_d of (6.13). Kept as the reference the non-singular law is
measured against; expect torque spikes and saturation.
"""

from __future__ import annotations

from dataclasses import dataclass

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
from replearn.options import expand
from replearn.plants.base import Measurement
from replearn.plants.flexible import FlexiblePlant


@dataclass(frozen=True)
class FlexibleSingularOptions(FlexibleOptions):
    """Kd, K, J and lambda1, which is lambda = lambda1 = lambda2 here ((6.10) needs them equal)."""

    owner = "controller 'flexible-singular'"


class FlexibleSingular(Controller):
    """The law (6.13)-(6.14): -Kd r2 + J v2' + du with r2' du fixed by (6.14).

    Options: :class:`FlexibleSingularOptions`; ``lambda1`` is lambda = lambda1 = lambda2 of
    (6.3)-(6.4).
    """

    name = "flexible-singular"
    summary = "flexible joints, K and J known: the singular first law (6.13)-(6.14), reference"
    plants = (FlexiblePlant,)
    plant_reason = "it commands the motors of flexible joints (6.1)-(6.2)"

    equations = expand("(6.1)-(6.15)")
    Options = FlexibleSingularOptions
    options: FlexibleSingularOptions

    def reset(self, task: Task) -> None:
        """Resolve K, J and the gains."""
        super().reset(task)
        n, o = task.model.dof, self.options
        self.stiffness, self.motor_inertia = joint_knowledge(
            task, o.stiffness, o.motor_inertia, self.name
        )
        self.kd = motor_loop_gain(o.kd, self.motor_inertia, task.dt)
        self.lam = per_joint(o.lambda1, n, "lambda1")
        self._traj = task.trajectory

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """(6.13): feedback -Kd r2 + du, feedforward J v2'."""
        check_motor_measured(y, self.name)
        v1, a1, r1, a2, r2 = sliding_errors(self._traj, i, y, self.lam, self.lam)
        qbar, qbar_v = y.q - y.motor_q, y.v - y.motor_v
        s = r1 @ link_torque(self.task.model, y.q, y.v, v1, a1) + qbar_v @ (
            self.stiffness * (qbar - qbar_v)
        )
        norm2 = float(r2 @ r2)
        du = r2 * (s / norm2) if norm2 > 0.0 else np.zeros_like(r2)
        return -self.kd * r2 + du, self.motor_inertia * a2
