"""High-gain learning (Bondi, Aicardi), (2.5)-(2.12), on any robot.

    u = m + Q - K q'' - L q' - P q                                   (2.6)
    m_0 = K q_d'' + L q_d' + P q_d                                   (2.7)
    m_i = m_{i-1} - (K e''_{i-1} + L e'_{i-1} + P e_{i-1}), e = q - q_d   (2.8)-(2.10)
    K = alpha K_bar, L = alpha L_bar, P = alpha P_bar                (2.11)

so the command of trial i is u_i = Q + (m_i - m_0) - (K e_i'' + L e_i' + P e_i): a
feedforward Q + m_i - m_0 (what is learned) and a feedback on the error and its first two
derivatives, which the trial after adds to the feedforward.

Readings and choices (ours, not the thesis's):

- Q. The text says "this requires Q = C[q_d(0)] and explains the assumption about the
  knowledge of C(q_0)", after assuming only g(q_0) known: the robot must be held at rest at
  q_d(0), so we read Q = g(q_d(0)), here from the nominal model.
- Accelerations are not measured: they are differences of the measured velocity. Within a
  trial only the backward difference (v(t_i) - v(t_{i-1})) / dt is known at t_i (the
  acceleration over the previous interval, one sample late). At t_0 there is no previous
  sample and the acceleration error is taken as 0 (q'' = q_d''(0)). Between trials the
  learning update uses the forward difference (v(t_{i+1}) - v(t_i)) / dt, the acceleration
  the command u(t_i) produced. With measurement noise these differences are mostly noise
  (10 % of q_d' over 1 ms): the law needs clean velocities.
- The one-sample delay bounds the acceleration gain: with a_i = M^-1 (... - K a_{i-1}), the
  sampled loop is stable only if the spectral radius of M^-1 K is below 1. The thesis's
  condition, alpha "sufficiently large" (2.12), cannot be checked; this one can, and caps
  alpha: :meth:`HighGain.reset` computes the spectral radius of the whole sampled loop
  (:func:`sampled_loop_radius`) on the nominal model along q_d and warns when it is >= 1.
  It is necessary, not sufficient: the true inertia may be smaller than the model's, and
  near 1 the loop rings at the sampling frequency into the effort limits (on the Panda with
  a 0.2 model error, alpha * kappa = 0.75 already diverges), so keep alpha * kappa <= 0.3.
- K_bar = kappa M~(q_d(t)), the nominal inertia along the desired motion (a diagonal K would
  have to stay below M / 26 on the Panda, whose M is strongly coupled), kappa = 0.1;
  L_bar = 2 w mean_t diag M~, P_bar = w^2 mean_t diag M~ (a critically damped PD of bandwidth
  w = 10 rad/s per joint, whatever the robot); alpha = 2. At alpha = 5 the diagonal
  velocity gain on the Panda's coupled inertia already makes the sampled loop unstable
  (radius 1.8; the check warns).
"""

from __future__ import annotations

import numpy as np

from replearn.controllers.arimoto import Gain, nominal_inertia_along, warn_if_fails
from replearn.controllers.base import Controller, Task
from replearn.errors import ReplearnError
from replearn.gains import per_joint, sampled_loop_radius
from replearn.plants.base import Measurement
from replearn.trial import Trial


class HighGain(Controller):
    """High-gain learning with acceleration, velocity and position gains (2.6)-(2.12).

    Args:
        alpha: the common scale of the three gains (2.11), > 0.
        kappa: K_bar relative to the nominal inertia along q_d, dimensionless, > 0.
        ka: K_bar as a fixed diagonal instead, N m s^2/rad per joint.
        kv: L_bar per joint, N m s/rad; default 2 w mean diag M~.
        kp: P_bar per joint, N m/rad; default w^2 mean diag M~.
        bandwidth: w of the default kv and kp, rad/s.
    """

    name = "high-gain"
    summary = (
        "high-gain learning u = m + Q - K q'' - L q' - P q, "
        "m_i = m_{i-1} - (K e'' + L e' + P e) (2.6)-(2.12)"
    )

    def __init__(
        self,
        alpha: float = 2.0,
        kappa: float = 0.1,
        ka: Gain | None = None,
        kv: Gain | None = None,
        kp: Gain | None = None,
        bandwidth: float = 10.0,
    ) -> None:
        if not alpha > 0:
            raise ReplearnError(f"alpha must be > 0 (2.11); got {alpha}.")
        if not kappa > 0:
            raise ReplearnError(f"kappa must be > 0; got {kappa}.")
        if not bandwidth > 0:
            raise ReplearnError(f"bandwidth must be > 0 rad/s; got {bandwidth}.")
        self.alpha, self.kappa, self.bandwidth = float(alpha), float(kappa), float(bandwidth)
        self._ka, self._kv, self._kp = ka, kv, kp

    def reset(self, task: Task) -> None:
        """Resolve K, L, P, set Q and m_0, and check the sampled acceleration loop."""
        super().reset(task)
        model, tr = task.model, task.trajectory
        n, w = model.dof, self.bandwidth
        M = nominal_inertia_along(task)
        inertia = np.mean(np.diagonal(M, axis1=1, axis2=2), axis=0)
        if self._ka is None:
            K_bar = self.kappa * M
        else:
            K_bar = np.broadcast_to(np.diag(per_joint(self._ka, n, "ka")), M.shape).copy()
        L_bar = 2.0 * w * inertia if self._kv is None else per_joint(self._kv, n, "kv")
        P_bar = w**2 * inertia if self._kp is None else per_joint(self._kp, n, "kp")
        self.K, self.L, self.P = self.alpha * K_bar, self.alpha * L_bar, self.alpha * P_bar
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
        self.m = self.m - (np.einsum("ijk,ik->ij", self.K, ea) + self.L * ev[:-1] + self.P * e[:-1])
