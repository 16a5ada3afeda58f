"""One trial's time series (arrays indexed by time step) and its figures."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from replearn.motion.trajectory import Trajectory


@dataclass
class Trial:
    """What happened in one repetition of the task.

    States are sampled at t_0..t_N (N + 1 rows), commands over the N steps between them
    (command i is held over [t_i, t_{i+1})).

    Attributes:
        index: 1 for the first trial.
        desired: the desired motion.
        q, v: true link positions and velocities, (N + 1, dof).
        q_measured, v_measured: what the sensors read (with noise, if any), (N + 1, dof).
        u: command applied after saturation, (N, dof).
        u_feedback, u_feedforward: the controller's two parts, before saturation, (N, dof).
        saturated_steps: steps in which at least one joint hit its effort limit.
        motor_q, motor_v: motor positions and velocities (flexible joints), or None.
        force: measured contact force (N), (N + 1, m), or None.
        force_desired: desired contact force (N), (N + 1, m), or None.
        extras: anything a controller or plant records (estimates over time, ...).
    """

    index: int
    desired: Trajectory
    q: np.ndarray
    v: np.ndarray
    q_measured: np.ndarray
    v_measured: np.ndarray
    u: np.ndarray
    u_feedback: np.ndarray
    u_feedforward: np.ndarray
    saturated_steps: int = 0
    motor_q: np.ndarray | None = None
    motor_v: np.ndarray | None = None
    force: np.ndarray | None = None
    force_desired: np.ndarray | None = None
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        """Sample times, s."""
        return self.desired.t

    @property
    def error(self) -> np.ndarray:
        """Position error e = q - q_d (true state), (N + 1, dof)."""
        return self.q - self.desired.q

    @property
    def velocity_error(self) -> np.ndarray:
        """Velocity error e' = q' - q_d', (N + 1, dof)."""
        return self.v - self.desired.v

    @property
    def measured_error(self) -> np.ndarray:
        """Position error as the sensors saw it, (N + 1, dof)."""
        return self.q_measured - self.desired.q

    @property
    def measured_velocity_error(self) -> np.ndarray:
        """Velocity error as the sensors saw it, (N + 1, dof)."""
        return self.v_measured - self.desired.v

    def metrics(self) -> dict[str, float]:
        """The per-trial figures of :func:`trial_metrics`."""
        return trial_metrics(self)


def rms(x: np.ndarray) -> float:
    """Root mean square over all samples and joints."""
    return float(np.sqrt(np.mean(np.square(x))))


def feedback_share(u_feedback: np.ndarray, u_feedforward: np.ndarray) -> float:
    """How much of the command the feedback gives: sum|u_fb| / (sum|u_fb| + sum|u_ff|).

    1 for pure feedback, 0 for pure feedforward; the thesis's figs. 8.21-8.22 show the
    command moving from the feedback to the feedforward as trials go on.
    """
    fb = float(np.sum(np.abs(u_feedback)))
    ff = float(np.sum(np.abs(u_feedforward)))
    return fb / (fb + ff) if fb + ff > 0 else 0.0


def trial_metrics(trial: Trial) -> dict[str, float]:
    """The figures of one trial, keyed as in the JSON of ``replearn run``.

    Errors are of the true state (not the noisy measurement): rad, or m for prismatic
    joints; force errors in N.

    - max_abs_error: max over time and joints of |e|.
    - rms_error, rms_velocity_error: RMS of e and e' over time and joints.
    - abs_sum_error, abs_sum_velocity_error: sum of |e| (|e'|) over samples and joints,
      the thesis's "absolute sum" (figs. 8.13-8.14).
    - feedback_share: see :func:`feedback_share`.
    - saturated_steps: steps with a joint at its effort limit.
    - mean_abs_force_error, max_abs_force_error: |f - f_d| where there is a force.
    """
    e, ev = trial.error, trial.velocity_error
    out = {
        "trial": trial.index,
        "max_abs_error": float(np.max(np.abs(e))),
        "rms_error": rms(e),
        "rms_velocity_error": rms(ev),
        "abs_sum_error": float(np.sum(np.abs(e))),
        "abs_sum_velocity_error": float(np.sum(np.abs(ev))),
        "feedback_share": feedback_share(trial.u_feedback, trial.u_feedforward),
        "rms_command": rms(trial.u),
        "saturated_steps": int(trial.saturated_steps),
    }
    if trial.force is not None and trial.force_desired is not None:
        ef = trial.force - trial.force_desired
        # A plant may say which samples are in contact (a wall is touched only part-time).
        mask = trial.extras.get("force_mask")
        if mask is not None and np.any(mask):
            ef = ef[np.asarray(mask, bool)]
        out["mean_abs_force_error"] = float(np.mean(np.abs(ef)))
        out["max_abs_force_error"] = float(np.max(np.abs(ef)))
    return out
