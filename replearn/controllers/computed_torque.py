"""Computed torque on the nominal model (the ch. 8 teacher, (8.8)); nothing is learned."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.gains import per_joint
from replearn.plants.base import Measurement
from replearn.plants.contact import ContactPlant
from replearn.plants.rigid import RigidPlant


class ComputedTorque(Controller):
    """u = M~(q) (q_d'' - kd e' - kp e) + C~(q, q') q' + g~(q) on the nominal model (8.8).

    The feedforward part is M~(q) q_d'' + C~ q' + g~, the feedback part M~(q)(-kd e' - kp e).

    Args:
        kp: position gain per joint, 1/s^2 (acceleration per rad); default w^2.
        kd: velocity gain per joint, 1/s; default 2 w.
        bandwidth: w, rad/s.
    """

    name = "computed-torque"
    plants = (RigidPlant, ContactPlant)
    summary = "computed torque on the nominal model, no learning (8.8)"

    def __init__(
        self,
        kp: float | Sequence[float] | None = None,
        kd: float | Sequence[float] | None = None,
        bandwidth: float = 10.0,
    ) -> None:
        self._kp, self._kd, self.bandwidth = kp, kd, bandwidth

    def reset(self, task: Task) -> None:
        """Resolve the gains (these multiply M~, so they are in 1/s^2 and 1/s)."""
        super().reset(task)
        n = task.model.dof
        w = self.bandwidth
        self.kp = per_joint(w**2 if self._kp is None else self._kp, n, "kp")
        self.kd = per_joint(2 * w if self._kd is None else self._kd, n, "kd")

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """M~ times the PD acceleration is feedback; the model torque along q_d'' is feedforward."""
        tr, model = self.task.trajectory, self.task.model
        M = model.mass_matrix(y.q)
        fb = M @ (-self.kp * (y.q - tr.q[i]) - self.kd * (y.v - tr.v[i]))
        ff = M @ tr.a[i] + model.nonlinear_effects(y.q, y.v)
        return fb, ff
