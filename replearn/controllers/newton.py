"""The Newton (model-based) learning update (2.27)-(2.30) with the nominal model.

Readings of the thesis, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.newton).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg

from replearn.controllers.base import Task
from replearn.controllers.convergence import warn_if_fails
from replearn.controllers.feedforward_ilc import FeedforwardILC, FeedforwardILCOptions
from replearn.core.trial import Trial
from replearn.model.gains import joint_inertia, per_joint
from replearn.options import Gain, expand, joints, word


@dataclass(frozen=True)
class NewtonOptions(FeedforwardILCOptions):
    """The step's form and size, u_0 and the current-trial PD.

    The PD is on by default: open loop, the first trial of a robot under a 20 % model error
    drifts far from q_d, where the linearization is useless.
    """

    owner = "controller 'newton'"

    step: str = word(
        "trial",
        ("trial", "sample"),
        help="Newton's step for the whole trial, or (2.30) as printed per sample (diverges)",
        equation="(2.30)",
    )
    gain: Gain = joints(
        1.0, unit="1", help="scales the step; 1 is Newton's, (0, 2) converges",
        equation="(2.25)",
    )  # fmt: skip


def velocity_markov_tail(
    inertia: np.ndarray, kp: np.ndarray, kd: np.ndarray, dt: float, steps: int
) -> np.ndarray:
    """Per joint, sum_{n>=2} |h_n| / h_1 of the velocity response to a held torque pulse.

    The joint is modelled as m q'' = u - kp q - kd q' (decoupled, linear), sampled with a
    zero-order hold at dt; h_n is the velocity n samples after a unit pulse of u. This is
    the infinity-norm of the off-diagonal part of the per-sample Newton iteration (2.30).
    """
    out = np.empty(inertia.size)
    for j, (m, p, d) in enumerate(zip(inertia, kp, kd, strict=True)):
        a = np.array([[0.0, 1.0, 0.0], [-p / m, -d / m, 1.0 / m], [0.0, 0.0, 0.0]])
        phi = scipy.linalg.expm(a * dt)
        A, B = phi[:2, :2], phi[:2, 2]
        x, h = B.copy(), np.empty(steps)
        for n in range(steps):
            h[n] = x[1]
            x = A @ x
        out[j] = float(np.sum(np.abs(h[1:])) / abs(h[0]))
    return out


class Newton(FeedforwardILC):
    """Newton's learning update (2.30) on the nominal model; see docs/readings.md.

    Options: :class:`NewtonOptions`.
    """

    name = "newton"
    summary = (
        "Newton (model-based) ILC update u^{i+1} = u^i + L e_{k+1}, nominal model (2.27)-(2.30)"
    )

    equations = expand("(2.25)-(2.30)")
    Options = NewtonOptions
    options: NewtonOptions

    def reset(self, task: Task) -> None:
        """Resolve the gain and check the iteration on the nominal model."""
        super().reset(task)
        model, tr = task.model, task.trajectory
        self.gain = per_joint(self.options.gain, model.dof, "gain")
        # On the nominal model the Newton step removes the whole error: I - L G phi = I - gain.
        self.condition = float(np.max(np.abs(1.0 - self.gain)))
        warn_if_fails(
            self.condition,
            "||I - L G phi|| (2.25)",
            "newton (2.30)",
            "Use a gain in (0, 2); 1 is Newton's step.",
        )
        self.tail = None
        if self.options.step == "sample":
            m = joint_inertia(model, tr.q[0])
            self.tail = velocity_markov_tail(m, self.kp, self.kd, tr.dt, tr.steps)
            warn_if_fails(
                float(np.max(self.tail)),
                "the off-diagonal norm of the per-sample Newton iteration",
                "newton step=sample (2.30 as printed)",
                "Each sample re-corrects the error of all earlier ones; use step=trial.",
            )

    def correction(self, trial: Trial) -> np.ndarray:
        """Newton's step from trial i, per sample (see docs/readings.md)."""
        model, tr = self.task.model, trial.desired
        dt, N = tr.dt, tr.steps
        q, v = trial.q_measured, trial.v_measured
        ev = tr.v - v
        eq = tr.q - q
        delta = np.empty((N, model.dof))
        for k in range(N):
            cfg = model.configuration(q[k])
            if self.options.step == "sample":
                delta[k] = model.mass_matrix(q[k]) @ ev[k + 1] / dt
                continue
            dq, dv, M = pin.computeRNEADerivatives(model.model, model.data, cfg, v[k], tr.a[k])
            M = np.triu(M) + np.triu(M, 1).T
            delta[k] = M @ (ev[k + 1] - ev[k]) / dt + dv @ ev[k] + dq @ eq[k]
        return delta * self.gain
