"""PD feedback plus a feedforward learned from it, (2.16)-(2.20)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from replearn.analysis.frozen import Frozen, Operator, frozen_rigid, rigid_model
from replearn.controllers.base import Controller, TableCommand, Task
from replearn.controllers.pd import PDOptions, pd_gains
from replearn.controllers.qfilter import (
    FilterOptions,
    apply_filter,
    filtered_map,
    forget,
    forgetting_of,
    make_qfilter,
    qfilter_option,
)
from replearn.core.trial import Trial
from replearn.options import expand, number, word
from replearn.plants.base import Measurement
from replearn.plants.rigid import RigidPlant


@dataclass(frozen=True)
class PDFeedforwardOptions(PDOptions, FilterOptions):
    """The PD's gains, the learning factor beta, H_1, the Q-filter and forgetting.

    The Q-filter is on by default (without it the error grows again after ~200 trials:
    docs/readings.md, "All day: defaults that hold"); ``qfilter=0`` is (2.20) as printed.
    """

    owner = "controller 'pd-feedforward'"
    #: with sensor noise (api.build): the Q-filter at the loop's cutoff and beta = 0.5 (at
    #: 0.9 the memory's error rose over the trials: docs/readings.md, replearn.controllers.qfilter)
    noise_defaults: ClassVar[dict[str, Any]] = {"qfilter": None, "beta": 0.5}

    qfilter: float | None = qfilter_option(on=True)

    beta: float = number(
        0.9,
        unit="1",
        help="learning factor; 0 < beta < 2 for convergence, the thesis advises < 1",
        equation="(2.19)",
        low=0.0,
        high=2.0,
        low_open=True,
        high_open=True,
        auto="the largest beta whose predicted per-trial contraction keeps a 10 % margin "
        "(replearn.controllers.frozen.auto_gain)",
    )
    start: str = word(
        "zero",
        ("zero", "model"),
        help="H_1: zero (the thesis's) or the nominal model's inverse dynamics along q_d",
        equation="(2.20)",
    )


class PDFeedforward(Controller):
    """u_i = T_i + H_i (2.16), T_i = -kp e - kd e' (PD), H_{i+1} = H_i + beta T_i (2.20).

    H is a torque per sample, learned between trials; the PD acts within each trial.
    Options: :class:`PDFeedforwardOptions`. With a Q-filter Q (on by default) and forgetting
    gamma (off by default) the update is H_{i+1} = H_i + Q(beta T_i) - gamma (H_i - H_1).
    ``beta=auto``: the trial model's choice (:func:`replearn.controllers.frozen.auto_gain`).
    """

    name = "pd-feedforward"
    plants = (RigidPlant,)  # on a wall: over the projection and force loop (adapters)
    summary = "PD plus learned feedforward H_{i+1} = H_i + beta T_i (2.16)-(2.20)"

    equations = expand("(2.16)-(2.20)")
    Options = PDFeedforwardOptions
    memory_fields = ("H",)
    options: PDFeedforwardOptions

    def reset(self, task: Task) -> None:
        """Resolve gains and set H_1."""
        super().reset(task)
        o = self.options
        self.kp, self.kd = pd_gains(task, o.kp, o.kd, o.bandwidth)
        tr = task.trajectory
        self.H = np.zeros((tr.steps, task.model.dof))
        if o.start == "model":
            for i in range(tr.steps):
                self.H[i] = task.model.inverse_dynamics(tr.q[i], tr.v[i], tr.a[i])
        self._q, self._v = tr.q, tr.v
        self.H_first = self.H.copy()
        self.qfilter = make_qfilter(o.qfilter, tr.dt, o.bandwidth)
        self.beta = o.beta
        if self.beta is None:
            from replearn.controllers.frozen import auto_gain

            self.beta = auto_gain(self, task)

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """T_i (feedback) and H_i (feedforward)."""
        return -self.kp * (y.q - self._q[i]) - self.kd * (y.v - self._v[i]), self.H[i]

    def table_command(self) -> TableCommand:
        """T_i and the table H (2.16)."""
        return TableCommand(self.kp, self.kd, self._q, self._v, self.H)

    def learn(self, trial: Trial) -> None:
        """(2.20) with the feedback actually applied in the trial."""
        step = apply_filter(self.qfilter, self.beta * trial.u_feedback)
        self.H = self.H + step + forget(self.H, self.H_first, self.options.forgetting)

    def back_off(self, factor: float) -> bool:
        """The learning factor beta of (2.20) times ``factor``."""
        self.beta = self.beta * factor
        return True

    def learning_map(self, task: Task) -> tuple[Operator, Operator]:
        """T = (1 - gamma) I + Q beta F of (2.20), F the PD's change per feedforward change."""
        self.reset(task)
        G = rigid_model(task, self.kp, self.kd)
        beta = self.beta
        return filtered_map(
            self,
            lambda x: beta * G.feedback_change(x),
            lambda x: beta * G.feedback_adjoint(x),
        )

    def frozen_map(self, task: Task, indices: np.ndarray, fresh: bool = True) -> Frozen:
        """(2.20) frozen at ``indices``: -beta K (zI - A_i)^-1 B_i, a zero diagonal block."""
        if fresh:
            self.reset(task)
        n = task.model.dof
        A, B, K = frozen_rigid(task, self.kp, self.kd, indices)
        beta = self.beta

        def inner(i: int, z: np.ndarray) -> np.ndarray:
            return -beta * np.einsum("ks,fsj->fkj", K, fz.response(i, z))

        def diagonal(i: int) -> np.ndarray:
            return np.zeros((n, n))  # fb_i does not see ff_i: the one-step delay

        fz = Frozen(
            A, B, K, n, inner, diagonal, forgetting_of(self), self.qfilter,
            np.asarray(self.kp, float), task.dt,
        )  # fmt: skip
        return fz
