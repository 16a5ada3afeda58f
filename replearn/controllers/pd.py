"""PD feedback alone: the reference every learning law must beat."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from replearn.controllers.base import Controller, TableCommand, Task
from replearn.model.gains import default_pd, per_joint
from replearn.options import Gain, Options, expand, joints, number
from replearn.plants.base import Measurement
from replearn.plants.rigid import RigidPlant


@dataclass(frozen=True)
class PDOptions(Options):
    """The PD loop's gains (every law with a current-trial PD takes these three)."""

    owner = "controller 'pd'"

    kp: Gain | None = joints(
        None, unit="N m/rad", help="position gain", auto="bandwidth^2 diag M~(q_d(0))"
    )
    kd: Gain | None = joints(
        None, unit="N m s/rad", help="velocity gain", auto="2 bandwidth diag M~(q_d(0))"
    )
    bandwidth: float = number(
        10.0, unit="rad/s", help="w of the default kp and kd", low=0.0, low_open=True
    )


class PD(Controller):
    """u = -kp e - kd e', with e = q - q_d (the feedback T_i of (2.16)); nothing is learned."""

    name = "pd"
    not_checkable = "it learns nothing: the same PD every trial, the error does not change"
    plants = (RigidPlant,)  # on a wall: over the projection and force loop (adapters)
    summary = "PD feedback only, no learning (reference)"
    equations = expand("(2.16)")
    Options = PDOptions
    options: PDOptions

    def reset(self, task: Task) -> None:
        """Resolve the gains against the model."""
        super().reset(task)
        o = self.options
        self.kp, self.kd = pd_gains(task, o.kp, o.kd, o.bandwidth)
        self._traj = task.trajectory

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """Feedback only."""
        tr = self._traj
        return -self.kp * (y.q - tr.q[i]) - self.kd * (y.v - tr.v[i]), np.zeros_like(y.q)

    def table_command(self) -> TableCommand:
        """The PD and a zero table."""
        tr = self._traj
        return TableCommand(self.kp, self.kd, tr.q, tr.v, np.zeros((tr.steps, tr.q.shape[1])))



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
