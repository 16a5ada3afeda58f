"""The discrete-time learning law with the central difference of the error (2.23)-(2.26).

The thesis writes the robot as x_{k+1} = psi(x_k) + phi(x_k) u_k, y_k = g(x_k) (2.23),
with the command held over [t_k, t_{k+1}), and the law

    u^{i+1}(t_k) = u^i(t_k) + L(y^i(t_k)) (e^i(t_{k+1}) - e^i(t_{k-1})) / 2       (2.24)

under ||I - L G phi|| <= rho < 1 (2.25), G = dg/dx (2.26).

Our readings:

- Output y = q' (joint velocity), as for Arimoto's law (2.3): with it G phi = dt M^-1 (to
  first order in dt) is invertible and the law is the sampled D-type with the central
  difference (the error e = q_d' - q' is the velocity error, its central difference the
  acceleration error times 2 dt). The position output, for which G phi = dt^2/2 M^-1, would
  need L ~ 1/dt^2 and amplifies the zero-order hold's sampling zero at z = -1.
- The factor 1/2. Of e(t_{k+1}) - e(t_{k-1}) only e(t_{k+1}) depends on u(t_k), so the
  diagonal of the trial-to-trial (lifted) iteration is I - (1/2) L G phi; the printed
  (2.25) drops the 1/2 (or, equivalently, it holds for the L of the law without the /2).
  We check max_k ||I - (1/2) L_k G phi_k|| < 1 on the nominal model along q_d.
- e(t_{-1}) := e(t_0) at the first sample (it is zero under the reset x_i(0) = x_d(0)).

The learning operator (our choice; the thesis leaves L(.) open):
L_k = (2 / dt) diag(gamma) M~(q_d(t_k)), so that (1/2) L G phi = diag(gamma) on the nominal
model and the rate does not depend on dt. gamma = 0.5 (default) makes the low-frequency
correction exact: both e(t_{k+1}) - e(t_k) and e(t_k) - e(t_{k-1}) are corrected at t_k
(and again at the neighbouring samples), so the central difference counts each torque error
twice; 0.5 halves it. The central difference is blind to an error alternating from sample to
sample (the Nyquist frequency), which this law never removes.

The dt-dependence of a discrete law: a fixed operator ``l`` (N m s/rad, per joint) may be
given instead; then (1/2) L G phi = l dt / (2 M), so (2.25) holds only for dt < 4 M / l, and
the rate 1 - l dt / (2 M) tends to 1 (no learning) as dt -> 0. The check warns accordingly.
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
from replearn.equations import expand
from replearn.gains import per_joint
from replearn.options import Gain, joints
from replearn.trial import Trial


@dataclass(frozen=True)
class DiscreteTimeOptions(FeedforwardILCOptions):
    """The learning operator L, u_0 and the current-trial PD.

    The PD is on by default: as printed the law is open loop, and a robot under a 20 % model
    error drifts in the first open-loop trial far from q_d, where the condition checked along
    q_d no longer holds, and the trials diverge (as for :mod:`arimoto`).
    """

    owner = "controller 'discrete-time'"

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
        """Resolve L along q_d and check (2.25) (with the 1/2, see the module docstring)."""
        super().reset(task)
        n, dt = task.model.dof, task.dt
        M = nominal_inertia_along(task)
        o = self.options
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
