"""One trial's time series: a plain result object with arrays indexed by time step."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from replearn.trajectory import Trajectory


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
        """The per-trial figures of :mod:`replearn.metrics`."""
        from replearn.metrics import trial_metrics

        return trial_metrics(self)
