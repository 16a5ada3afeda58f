"""PD feedback plus a feedforward learned from it, (2.16)-(2.20)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.controllers.pd import pd_gains
from replearn.errors import ReplearnError
from replearn.plants.base import Measurement
from replearn.plants.contact import ContactPlant
from replearn.plants.rigid import RigidPlant
from replearn.trial import Trial


class PDFeedforward(Controller):
    """u_i = T_i + H_i (2.16), T_i = -kp e - kd e' (PD), H_{i+1} = H_i + beta T_i (2.20).

    H is a torque per sample, learned between trials; the PD acts within each trial.

    Args:
        kp, kd: PD gains per joint (N m/rad, N m s/rad); default scaled by the model inertia.
        beta: learning factor, 0 < beta < 2 for convergence (2.19); the thesis advises < 1.
        bandwidth: of the default PD gains, rad/s.
        start: initial feedforward H_1: 'zero' (the thesis's) or 'model' (the nominal
            model's inverse dynamics along q_d).
    """

    name = "pd-feedforward"
    plants = (RigidPlant, ContactPlant)
    summary = "PD plus learned feedforward H_{i+1} = H_i + beta T_i (2.16)-(2.20)"

    def __init__(
        self,
        kp: float | Sequence[float] | None = None,
        kd: float | Sequence[float] | None = None,
        beta: float = 0.9,
        bandwidth: float = 10.0,
        start: str = "zero",
    ) -> None:
        if not 0 < beta < 2:
            raise ReplearnError(f"beta must be in (0, 2) for (2.20) to converge; got {beta}.")
        if start not in ("zero", "model"):
            raise ReplearnError(f"start must be 'zero' or 'model'; got '{start}'.")
        self._kp, self._kd, self.beta, self.bandwidth, self.start = kp, kd, beta, bandwidth, start

    def reset(self, task: Task) -> None:
        """Resolve gains and set H_1."""
        super().reset(task)
        self.kp, self.kd = pd_gains(task, self._kp, self._kd, self.bandwidth)
        tr = task.trajectory
        self.H = np.zeros((tr.steps, task.model.dof))
        if self.start == "model":
            for i in range(tr.steps):
                self.H[i] = task.model.inverse_dynamics(tr.q[i], tr.v[i], tr.a[i])
        self._q, self._v = tr.q, tr.v

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """T_i (feedback) and H_i (feedforward)."""
        return -self.kp * (y.q - self._q[i]) - self.kd * (y.v - self._v[i]), self.H[i]

    def learn(self, trial: Trial) -> None:
        """(2.20) with the feedback actually applied in the trial."""
        self.H = self.H + self.beta * trial.u_feedback
