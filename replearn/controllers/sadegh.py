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
from replearn.controllers.qfilter import (
    FilterOptions,
    apply_filter,
    forget,
    make_qfilter,
    qfilter_option,
)
from replearn.core.trial import LawRecord, Trial
from replearn.model.gains import (
    SAMPLED_GAIN_MARGIN,
    gravity_stiffness_along,
    per_joint,
    sampled_loop_radius,
)
from replearn.options import Gain, expand, joints, number, word
from replearn.plants.base import Measurement


@dataclass(frozen=True)
class SadeghOptions(FilterOptions):
    """The gains of (2.36)-(2.37), the projection band (2.39), the first w_hat, the Q-filter.

    The Q-filter is on by default (the learned w_hat otherwise grows again after a few
    hundred trials: docs/readings.md, "All day: defaults that hold"); ``qfilter=0`` is the
    law as printed.
    """

    owner = "controller 'sadegh'"

    qfilter: float | None = qfilter_option(on=True)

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
    bandwidth: float | None = number(
        None,
        unit="rad/s",
        help="w of the default gains",
        low=0.0,
        low_open=True,
        auto="10, raised to sqrt(2 K_g,j / I_j) where gravity stiffens a joint more than K_p",
    )


#: w of the default gains where gravity does not stiffen a joint more than K_p, rad/s (the
#: thesis gives none; the ch. 2 figures are at 10).
BASE_BANDWIDTH = 10.0

#: the per-trial contraction of the slow error that the default bandwidth keeps on every
#: joint (our choice): (3/4)^9 = 0.075 over ten trials, inside the ch. 2 bar of 0.10.
CONTRACTION = 0.75


def slow_contraction(
    kd: np.ndarray, kp: np.ndarray, kl: np.ndarray, lam: np.ndarray, k_g: np.ndarray
) -> np.ndarray:
    """The factor by which one trial of (2.36)-(2.38) shrinks a slow error, per joint.

    Frozen at a posture, decoupled, and quasi-static (e'' = 0, r = e' + lambda e ~ lambda e on
    the slow part of the error), the arm M e'' + K_g e = w_hat - w_r - K_d r - K_p e gives
    w~_k = (K_d lambda + K_p + K_g) e_k for w~_k = w_hat_k - w_r, and (2.38),
    w_hat_k = w_hat_{k-1} - K_L r_k, gives w~_k = w~_{k-1} - K_L lambda e_k, so

        e_k / e_{k-1} = (K_d lambda + K_p + K_g) / ((K_d + K_L) lambda + K_p + K_g).

    Args:
        kd: K_d of (2.36), (dof,), N m s/rad.
        kp: K_p of (2.36), (dof,), N m/rad.
        kl: K_L of (2.38), (dof,), N m s/rad.
        lam: lambda of r = e' + lambda e, (dof,), 1/s.
        k_g: gravity stiffness d g_j / d q_j, (dof,), N m/rad
            (:func:`replearn.model.gains.gravity_stiffness_along`).
    """
    held = kd * lam + kp + k_g
    return held / (held + kl * lam)


def default_bandwidth(task: Task, M: np.ndarray, inertia: np.ndarray) -> float:
    """w of the default gains: :data:`BASE_BANDWIDTH`, raised where gravity slows learning.

    With the default gains (K_d = K_L = w I_j, K_p = w^2 I_j / 2, lambda = w / 2),
    :func:`slow_contraction` is (w^2 + g_j) / (1.5 w^2 + g_j) with g_j = K_g,j / I_j: 2/3
    without gravity, and at most :data:`CONTRACTION` = 3/4 while w^2 >= 2 g_j, i.e.
    K_p >= K_g,j. A joint that hangs from a heavy posture (the xArm7's wrist joint 6:
    K_g / I = 83 s^-2 at its largest) holds its error by gravity's stiffness rather than by
    the feedback's, r is small and w_hat learns slowly (0.79 a trial at w = 10, as
    measured). So w = max(10, sqrt(2 max_j K_g,j / I_j)), K_g,j the largest gravity
    stiffness along q_d on the nominal model; the raise is stepped back (by 20 %, not below
    10) until the sampled loop keeps the gain margin
    :data:`~replearn.model.gains.SAMPLED_GAIN_MARGIN`. Where gravity softens a joint (K_g < 0)
    the error falls faster than 2/3 and w stays 10.

    Args:
        task: the desired motion and the nominal model.
        M: nominal inertia along the motion, (N, dof, dof).
        inertia: I_j, the joint inertia the default gains are scaled by, (dof,).
    """
    k_g = gravity_stiffness_along(task.model, task.trajectory.q)
    w = max(BASE_BANDWIDTH, float(np.sqrt(2.0 * np.max(np.maximum(k_g, 0.0) / inertia))))

    def keeps_margin(w: float) -> bool:
        kd, kp, kl, lam = default_gains(w, inertia)
        return loop_radius(M, kd, kp, kl, lam, task.dt, SAMPLED_GAIN_MARGIN) < 1.0

    while w > BASE_BANDWIDTH and not keeps_margin(w):
        w = max(BASE_BANDWIDTH, 0.8 * w)
    return w


def default_gains(w: float, inertia: np.ndarray) -> tuple[np.ndarray, ...]:
    """K_d, K_p, K_L, lambda of (2.36)-(2.38) at bandwidth w: w I, w^2 I / 2, w I, w / 2."""
    return w * inertia, 0.5 * w**2 * inertia, w * inertia, np.full(inertia.shape, 0.5 * w)


def loop_radius(
    M: np.ndarray,
    kd: np.ndarray,
    kp: np.ndarray,
    kl: np.ndarray,
    lam: np.ndarray,
    dt: float,
    scale: float = 1.0,
) -> float:
    """Spectral radius of the sampled loop u = -(K_d + K_L)(e' + lambda e) - K_p e near e = 0.

    ``scale`` multiplies the gains (a gain margin: the loop at scale x the gains).
    """
    kv = kd + kl
    return sampled_loop_radius(M, scale * (kp + lam * kv), scale * kv, None, dt)


def project(value: np.ndarray, lower: np.ndarray, upper: np.ndarray, delta: np.ndarray):
    """The projection (2.39), element-wise: outside [lower - delta, upper + delta] -> bound."""
    out = np.where(value < lower - delta, lower, value)
    return np.where(value > upper + delta, upper, out)


class Sadegh(Controller):
    """Nonlinear repetitive control with projection (2.36)-(2.39); see docs/readings.md.

    Options: :class:`SadeghOptions`.
    """

    name = "sadegh"
    memory_fields = ("w_last",)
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
        n = task.model.dof
        M = nominal_inertia_along(task)
        inertia = np.mean(np.diagonal(M, axis1=1, axis2=2), axis=0)
        w = default_bandwidth(task, M, inertia) if o.bandwidth is None else o.bandwidth
        self.bandwidth_used = w

        def gain(value: Gain | None, default: np.ndarray, name: str, **kw: Any) -> np.ndarray:
            return default if value is None else per_joint(value, n, name, **kw)

        kd, kp, kl, lam = default_gains(w, inertia)
        self.kd = gain(o.kd, kd, "kd")
        self.kp = gain(o.kp, kp, "kp")
        self.kl = gain(o.kl, kl, "kl")
        self.lam = gain(o.lam, lam, "lam")
        self.sigma = gain(o.sigma, self.kd, "sigma", allow_zero=True)
        self.condition = loop_radius(M, self.kd, self.kp, self.kl, self.lam, task.dt)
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
        self.w_first = self.w_last.copy()
        self.qfilter = make_qfilter(o.qfilter, task.dt, w)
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
        """The w_hat of this trial becomes w_hat(t - T) of the next (2.38).

        With a Q-filter Q and forgetting gamma: w_hat(t - T) of the next trial is
        w_last + Q(w_hat - w_last) - gamma (w_last - w_hat_0), projected again (2.39).
        """
        if self.qfilter is None and not self.options.forgetting:
            self.w_last = self.w_hat.copy()
            return
        step = apply_filter(self.qfilter, self.w_hat - self.w_last)
        w = self.w_last + step + forget(self.w_last, self.w_first, self.options.forgetting)
        self.w_last = project(w, self.lower, self.upper, self.delta)  # (2.39)

    def back_off(self, factor: float) -> bool:
        """K_L of the update (2.38) times ``factor``; K_d takes the rest of it.

        The gain on r within the trial, K_d + K_L, is unchanged; w_hat learns ``factor`` times
        as much per trial.
        """
        self.kd = self.kd + (1.0 - factor) * self.kl
        self.kl = factor * self.kl
        return True

    def record(self) -> LawRecord:
        """How many samples of the trial the projection (2.39) changed."""
        return LawRecord(figures={"projected_samples": self._projected})
