"""PD feedback alone: the reference every learning law must beat."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.gains import default_pd, per_joint
from replearn.plants.base import Measurement


class PD(Controller):
    """u = -kp e - kd e', with e = q - q_d; nothing is learned.

    Args:
        kp: position gain per joint (N m/rad); default w^2 diag M(q_d(0)) of the model.
        kd: velocity gain per joint (N m s/rad); default 2 w diag M(q_d(0)).
        bandwidth: w of the default gains, rad/s.
    """

    name = "pd"
    plants = ("rigid", "contact")
    summary = "PD feedback only, no learning (reference)"

    def __init__(
        self,
        kp: float | Sequence[float] | None = None,
        kd: float | Sequence[float] | None = None,
        bandwidth: float = 10.0,
    ) -> None:
        self._kp, self._kd, self.bandwidth = kp, kd, bandwidth

    def reset(self, task: Task) -> None:
        """Resolve the gains against the model."""
        super().reset(task)
        self.kp, self.kd = pd_gains(task, self._kp, self._kd, self.bandwidth)
        self._traj = task.trajectory

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """Feedback only."""
        tr = self._traj
        return -self.kp * (y.q - tr.q[i]) - self.kd * (y.v - tr.v[i]), np.zeros_like(y.q)


def pd_gains(
    task: Task,
    kp: float | Sequence[float] | None,
    kd: float | Sequence[float] | None,
    bandwidth: float = 10.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Validated (kp, kd) per joint; defaults from the model's inertia at the start."""
    n = task.model.dof
    dkp, dkd = default_pd(task.model, task.trajectory.q[0], bandwidth)
    return (
        dkp if kp is None else per_joint(kp, n, "kp"),
        dkd if kd is None else per_joint(kd, n, "kd"),
    )
