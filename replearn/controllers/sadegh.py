"""Sadegh's nonlinear repetitive law with a projected periodic feedforward (2.31)-(2.40).

Readings, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.sadegh).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.controllers.convergence import warn_if_fails
from replearn.controllers.feedforward_ilc import model_torque_along, nominal_inertia_along
from replearn.equations import expand
from replearn.gains import per_joint, sampled_loop_radius
from replearn.options import Gain, Options, joints, number, word
from replearn.plants.base import Measurement
from replearn.trial import Trial


@dataclass(frozen=True)
class SadeghOptions(Options):
    """The gains of (2.36)-(2.37), the projection band (2.39) and the first w_hat."""

    owner = "controller 'sadegh'"

    kd: Gain | None = joints(
        None, unit="N m s/rad", help="K_d", equation="(2.36)", auto="bandwidth I_j"
    )
    kp: Gain | None = joints(
        None, unit="N m/rad", help="K_p", equation="(2.36)", auto="bandwidth^2 I_j / 2"
    )
    kl: Gain | None = joints(
        None, unit="N m s/rad", help="K_L, the learning gain", equation="(2.38)",
        auto="bandwidth I_j",
    )  # fmt: skip
    lam: Gain | None = joints(
        None, unit="1/s", help="lambda of r = e' + lambda e", equation="(2.36)",
        auto="bandwidth / 2",
    )  # fmt: skip
    sigma: Gain | None = joints(
        None, unit="N m s/rad^3", help="sigma of the robust term; 0 switches it off",
        equation="(2.37)", low=0.0, low_open=False, auto="kd",
    )  # fmt: skip
    margin: float = number(
        0.5,
        unit="1",
        help="half-width of the projection band, a fraction of the joint's largest nominal "
        "torque along q_d (0.5 for 50 %)",
        equation="(2.39)",
        low=0.0,
        low_open=True,
    )
    start: str = word(
        "model", ("model", "zero"), help="w_hat of the first trial", equation="(2.38)"
    )
    bandwidth: float = number(
        10.0, unit="rad/s", help="w of the default gains", low=0.0, low_open=True
    )


def project(value: np.ndarray, lower: np.ndarray, upper: np.ndarray, delta: np.ndarray):
    """The projection (2.39), element-wise: outside [lower - delta, upper + delta] -> bound."""
    out = np.where(value < lower - delta, lower, value)
    return np.where(value > upper + delta, upper, out)


class Sadegh(Controller):
    """Nonlinear repetitive control with projection (2.36)-(2.39); see docs/readings.md.

    Options: :class:`SadeghOptions`.
    """

    name = "sadegh"
    memory = ("w_last",)
    summary = (
        "Sadegh's repetitive law u = w_hat - Kd r - Kp e - sigma r |e|^2, "
        "w_hat learned with projection (2.36)-(2.39)"
    )

    equations = expand("(2.31)-(2.40)")
    Options = SadeghOptions
    options: SadeghOptions

    def reset(self, task: Task) -> None:
        """Resolve the gains, the bounds of w_r along q_d and the first w_hat."""
        super().reset(task)
        o = self.options
        n, w = task.model.dof, o.bandwidth
        M = nominal_inertia_along(task)
        inertia = np.mean(np.diagonal(M, axis1=1, axis2=2), axis=0)

        def gain(value: Gain | None, default: np.ndarray, name: str, **kw: Any) -> np.ndarray:
            return default if value is None else per_joint(value, n, name, **kw)

        self.kd = gain(o.kd, w * inertia, "kd")
        self.kp = gain(o.kp, 0.5 * w**2 * inertia, "kp")
        self.kl = gain(o.kl, w * inertia, "kl")
        self.lam = gain(o.lam, np.full(n, 0.5 * w), "lam")
        self.sigma = gain(o.sigma, self.kd, "sigma", allow_zero=True)
        # Within a trial, near e = 0: u = -(K_d + K_L)(e' + lambda e) - K_p e.
        kv = self.kd + self.kl
        self.condition = sampled_loop_radius(M, self.kp + self.lam * kv, kv, None, task.dt)
        warn_if_fails(
            self.condition,
            "the spectral radius of the sampled loop of K_d, K_L, K_p",
            "sadegh (2.36)",
            "The gains are too high for dt: lower kd, kl, kp or lam, or shorten dt.",
        )
        w_model = model_torque_along(task)
        half = o.margin * np.max(np.abs(w_model), axis=0)
        half = np.maximum(half, 1e-6 * max(float(np.max(half)), 1.0))  # no zero-width band
        self.lower, self.upper = w_model - half, w_model + half
        self.delta = 0.1 * half
        self.w_last = w_model if o.start == "model" else np.zeros_like(w_model)
        self.w_hat = self.w_last.copy()
        self._tr = task.trajectory

    def start_trial(self, index: int) -> None:
        """Count the projections of this trial afresh."""
        self._projected = 0

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """Feedback -K_d r - K_p e - sigma r ||e||^2; feedforward w_hat(t_i) of (2.38)."""
        tr = self._tr
        e = y.q - tr.q[i]
        r = y.v - tr.v[i] + self.lam * e
        w_star = self.w_last[i] - self.kl * r
        w_hat = project(w_star, self.lower[i], self.upper[i], self.delta)
        self._projected += int(np.any(w_hat != w_star))
        self.w_hat[i] = w_hat
        fb = -self.kd * r - self.kp * e - self.sigma * r * float(e @ e)
        return fb, w_hat

    def learn(self, trial: Trial) -> None:
        """The w_hat of this trial becomes w_hat(t - T) of the next."""
        self.w_last = self.w_hat.copy()

    def record(self) -> dict[str, Any]:
        """How many samples of the trial the projection (2.39) changed."""
        return {"summary": {"projected_samples": self._projected}}
