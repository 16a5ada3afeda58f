"""High-gain learning (Bondi, Aicardi), (2.5)-(2.12), on any robot.

Readings of the thesis, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.high_gain).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.controllers.convergence import warn_if_fails
from replearn.controllers.feedforward_ilc import nominal_inertia_along
from replearn.core.trial import Trial
from replearn.errors import ReplearnWarning
from replearn.model.gains import SAMPLED_GAIN_MARGIN, per_joint, sampled_loop_radius, sampled_scale
from replearn.options import Gain, Options, expand, joints, number
from replearn.plants.base import Measurement
from replearn.plants.contact import ContactPlant


@dataclass(frozen=True)
class HighGainOptions(Options):
    """The common scale alpha and the three gains K_bar, L_bar, P_bar of (2.11)."""

    owner = "controller 'high-gain'"

    alpha: float = number(
        2.0,
        unit="1",
        help="common scale of the three gains; keep alpha * kappa well below 1",
        equation="(2.11)",
        low=0.0,
        low_open=True,
    )
    kappa: float = number(
        0.1,
        unit="1",
        help="K_bar relative to the nominal inertia along q_d",
        equation="(2.11)",
        low=0.0,
        low_open=True,
    )
    ka: Gain | None = joints(
        None,
        unit="N m s^2/rad",
        help="K_bar as a fixed diagonal instead of kappa M~",
        equation="(2.11)",
        auto="kappa M~(q_d(t))",
    )
    kv: Gain | None = joints(
        None, unit="N m s/rad", help="L_bar", equation="(2.11)", auto="2 bandwidth mean diag M~"
    )
    kp: Gain | None = joints(
        None, unit="N m/rad", help="P_bar", equation="(2.11)", auto="bandwidth^2 mean diag M~"
    )
    bandwidth: float = number(
        10.0, unit="rad/s", help="w of the default kv and kp", low=0.0, low_open=True
    )


#: options that, when given, are the user's gains: the sampled-loop guard leaves them be.
GAIN_OPTIONS = {"alpha", "kappa", "ka", "kv", "kp", "bandwidth"}


class HighGain(Controller):
    """High-gain learning with acceleration, velocity and position gains (2.6)-(2.12).

    Options: :class:`HighGainOptions`.
    """

    name = "high-gain"
    refuses = {
        ContactPlant: "its acceleration feedback K e'' (2.6) acts on the wall's contact "
        "dynamics along the normal: on the Panda the force error grew 45-fold over 10 trials"
    }
    memory_fields = ("m",)
    summary = (
        "high-gain learning u = m + Q - K q'' - L q' - P q, "
        "m_i = m_{i-1} - (K e'' + L e' + P e) (2.6)-(2.12)"
    )

    equations = expand("(2.5)-(2.12)")
    Options = HighGainOptions
    options: HighGainOptions

    def reset(self, task: Task) -> None:
        """Resolve K, L, P, set Q and m_0, and check the sampled acceleration loop."""
        super().reset(task)
        model, tr, o = task.model, task.trajectory, self.options
        n, w = model.dof, o.bandwidth
        M = nominal_inertia_along(task)
        inertia = np.mean(np.diagonal(M, axis1=1, axis2=2), axis=0)
        if o.ka is None:
            K_bar = o.kappa * M
        else:
            K_bar = np.broadcast_to(np.diag(per_joint(o.ka, n, "ka")), M.shape).copy()
        L_bar = 2.0 * w * inertia if o.kv is None else per_joint(o.kv, n, "kv")
        P_bar = w**2 * inertia if o.kp is None else per_joint(o.kp, n, "kp")
        alpha = o.alpha
        if not GAIN_OPTIONS & set(o.changed()):
            a = o.alpha
            alpha = a * sampled_scale(M, a * P_bar, a * L_bar, a * K_bar, tr.dt)
            if alpha < o.alpha:
                warnings.warn(
                    f"high-gain: default alpha lowered from {o.alpha:g} to {alpha:.3g} so that "
                    f"the sampled loop on {model.name} keeps a gain margin of "
                    f"{SAMPLED_GAIN_MARGIN:g} at dt = {tr.dt:g} s; give alpha to override.",
                    ReplearnWarning,
                    stacklevel=3,
                )
        self.alpha_used = alpha
        self.K, self.L, self.P = alpha * K_bar, alpha * L_bar, alpha * P_bar
        self.Q = model.gravity(tr.q[0])
        self.m = np.zeros((tr.steps, n))  # m_i - m_0, learned
        self.condition = sampled_loop_radius(M, self.P, self.L, self.K, tr.dt)
        warn_if_fails(
            self.condition,
            "the spectral radius of the sampled feedback loop (the differenced acceleration "
            "is one sample late; about that of M~^-1 K)",
            "high-gain (2.6)",
            "Lower alpha or kappa (ka); keep alpha * kappa well below 1.",
        )
        self._tr = tr
        self._dt = tr.dt
        self.rate = 1.0  # the share of (2.10)'s step applied (back_off lowers it)

    def start_trial(self, index: int) -> None:
        """Forget the last velocity error (the acceleration at t_0 is taken as 0)."""
        self._last_ev = None

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """Feedback -(K e'' + L e' + P e), feedforward Q + m_i - m_0."""
        tr = self._tr
        e, ev = y.q - tr.q[i], y.v - tr.v[i]
        ea = np.zeros_like(ev) if self._last_ev is None else (ev - self._last_ev) / self._dt
        self._last_ev = ev
        fb = -(self.K[i] @ ea + self.L * ev + self.P * e)
        return fb, self.Q + self.m[i]

    def learn(self, trial: Trial) -> None:
        """(2.10): m_{i+1} = m_i - (K e'' + L e' + P e) of trial i, e'' by forward difference."""
        e, ev = trial.measured_error, trial.measured_velocity_error
        ea = (ev[1:] - ev[:-1]) / trial.desired.dt
        step = np.einsum("ijk,ik->ij", self.K, ea) + self.L * ev[:-1] + self.P * e[:-1]
        self.m = self.m - (step if self.rate == 1.0 else self.rate * step)

    def back_off(self, factor: float) -> bool:
        """The step of (2.10) times ``factor``; the feedback K, L, P within the trial is kept."""
        self.rate *= factor
        return True
