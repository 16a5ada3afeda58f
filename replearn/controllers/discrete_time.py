"""The discrete-time learning law with the central difference of the error (2.23)-(2.26).

Readings of the thesis, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.discrete_time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replearn.controllers.base import Task
from replearn.controllers.convergence import max_norm, warn_if_fails
from replearn.controllers.feedforward_ilc import (
    FeedforwardILC,
    FeedforwardILCOptions,
    nominal_inertia_along,
    velocity_error,
)
from replearn.controllers.qfilter import qfilter_option
from replearn.core.trial import Trial
from replearn.model.gains import per_joint
from replearn.options import Gain, expand, joints


@dataclass(frozen=True)
class DiscreteTimeOptions(FeedforwardILCOptions):
    """The learning operator L, u_0 and the current-trial PD.

    The PD is on by default: as printed the law is open loop, and a robot under a 20 % model
    error drifts in the first open-loop trial far from q_d, where the condition checked along
    q_d no longer holds, and the trials diverge (as for :mod:`arimoto`).
    """

    owner = "controller 'discrete-time'"

    #: on by default: without it the error grows again after ~10 trials (docs/readings.md,
    #: "All day: defaults that hold"); qfilter=0 is (2.24) as printed.
    qfilter: float | None = qfilter_option(on=True)

    gamma: Gain = joints(
        0.5, unit="1", help="(1/2) L G phi on the nominal model; 0.5 makes the low-frequency "
        "correction exact", equation="(2.25)",
    )  # fmt: skip
    l: Gain | None = joints(  # noqa: E741 - the thesis's name of the operator
        None, unit="N m s/rad", help="a fixed diagonal L instead; (2.25) then depends on dt",
        equation="(2.24)", auto="(2 / dt) diag(gamma) M~(q_d(t))",
    )  # fmt: skip


class DiscreteTime(FeedforwardILC):
    """(2.24): u^{i+1}(t_k) = u^i(t_k) + L (e(t_{k+1}) - e(t_{k-1})) / 2, velocity output.

    Options: :class:`DiscreteTimeOptions`.
    """

    name = "discrete-time"
    summary = "discrete-time ILC with the central difference of the error (2.23)-(2.26)"

    equations = expand("(2.23)-(2.26)")
    Options = DiscreteTimeOptions
    options: DiscreteTimeOptions

    def reset(self, task: Task) -> None:
        """Resolve L along q_d and check (2.25) (with the 1/2, see docs/readings.md)."""
        super().reset(task)
        n, dt = task.model.dof, task.dt
        M = nominal_inertia_along(task)
        o = self.options
        self.gamma: np.ndarray | None
        if o.l is None:
            self.gamma = per_joint(o.gamma, n, "gamma")
            self.L = 2.0 / dt * self.gamma[None, :, None] * M  # (2 / dt) diag(gamma) M~
        else:
            self.gamma = None
            self.L = np.broadcast_to(np.diag(per_joint(o.l, n, "l")), M.shape).copy()
        # G phi = dt M~^-1, so (1/2) L G phi = (dt / 2) L M~^-1 (= diag(gamma) by default).
        L_Minv = np.swapaxes(np.linalg.solve(M, np.swapaxes(self.L, 1, 2)), 1, 2)
        self.condition = max_norm(np.eye(n) - 0.5 * dt * L_Minv)
        warn_if_fails(
            self.condition,
            "max_k ||I - L G phi / 2|| (2.25)",
            "discrete-time (2.24)",
            "Use gamma in (0, 2) (0.5 is the default), or a fixed l below 4 M / dt.",
        )

    def correction(self, trial: Trial) -> np.ndarray:
        """(L_k / 2) (e(t_{k+1}) - e(t_{k-1})) for k = 0..N-1, e the velocity error."""
        e = velocity_error(trial)
        before = np.vstack([e[:1], e[:-2]])  # e(t_{k-1}), with e(t_{-1}) := e(t_0)
        return 0.5 * np.einsum("ijk,ik->ij", self.L, e[1:] - before)
