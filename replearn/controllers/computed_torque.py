"""Computed torque on the nominal model (the ch. 8 teacher, (8.8)); nothing is learned."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replearn.controllers.base import Controller, TableCommand, Task
from replearn.model.gains import per_joint
from replearn.options import Gain, Options, expand, joints, number
from replearn.plants.base import Measurement
from replearn.plants.rigid import RigidPlant


@dataclass(frozen=True)
class ComputedTorqueOptions(Options):
    """The PD acceleration's gains (they multiply M~, so they are in 1/s^2 and 1/s)."""

    owner = "controller 'computed-torque'"

    kp: Gain | None = joints(
        None, unit="1/s^2", help="position gain (acceleration per rad)", equation="(8.7)",
        auto="bandwidth^2",
    )  # fmt: skip
    kd: Gain | None = joints(
        None, unit="1/s", help="velocity gain", equation="(8.7)", auto="2 bandwidth"
    )
    bandwidth: float = number(
        10.0, unit="rad/s", help="w of the default kp and kd", low=0.0, low_open=True
    )


class ComputedTorque(Controller):
    """u = M~(q) (q_d'' - kd e' - kp e) + C~(q, q') q' + g~(q) on the nominal model (8.8).

    The feedforward part is M~(q) q_d'' + C~ q' + g~, the feedback part M~(q)(-kd e' - kp e).
    Options: :class:`ComputedTorqueOptions`.
    """

    name = "computed-torque"
    not_checkable = "it learns nothing between trials"
    plants = (RigidPlant,)  # on a wall: over the projection and force loop (adapters)
    summary = "computed torque on the nominal model, no learning (8.8)"

    equations = expand("(8.5)-(8.8)")
    Options = ComputedTorqueOptions
    options: ComputedTorqueOptions

    def reset(self, task: Task) -> None:
        """Resolve the gains (these multiply M~, so they are in 1/s^2 and 1/s)."""
        super().reset(task)
        n, o = task.model.dof, self.options
        w = o.bandwidth
        self.kp = per_joint(w**2 if o.kp is None else o.kp, n, "kp")
        self.kd = per_joint(2 * w if o.kd is None else o.kd, n, "kd")

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """M~ times the PD acceleration is feedback; the model torque along q_d'' is feedforward."""
        tr, model = self.task.trajectory, self.task.model
        M = model.mass_matrix(y.q)
        fb = M @ (-self.kp * (y.q - tr.q[i]) - self.kd * (y.v - tr.v[i]))
        ff = M @ tr.a[i] + model.nonlinear_effects(y.q, y.v)
        return fb, ff

    def table_command(self) -> TableCommand:
        """(8.8) on the nominal model, the table q_d''; M~ products: within rounding."""
        tr = self.task.trajectory
        return TableCommand(
            self.kp, self.kd, tr.q, tr.v, tr.a[: tr.steps], model=self.task.model, exact=False
        )
