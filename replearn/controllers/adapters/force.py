"""A rigid law on a surface: motion along it from the law, force normal to it from a force loop.

Readings of the thesis, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.adapters.force).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from replearn.controllers.adapters.base import OverPlant
from replearn.controllers.base import Task
from replearn.core.trial import LawRecord, Trial
from replearn.errors import ReplearnError
from replearn.model.constraints import Constraint
from replearn.options import Options, number
from replearn.plants.base import Measurement
from replearn.plants.constrained import ConstrainedPlant
from replearn.plants.contact import ContactPlant, WallContact

#: k_i dt of the default integral on a rigid constraint (our choice: its pole at 0.5).
CONSTRAINT_INTEGRAL_DT = 0.5
#: rate of the default integral on a wall, rad/s (our choice, as the PD's 10 rad/s).
WALL_FORCE_BANDWIDTH = 10.0
#: D_n dt / Lambda at most (our choice, as the motor loops').
MAX_DAMPING_DT = 0.5


@dataclass(frozen=True)
class ForceLoopOptions(Options):
    """The force loop along a surface's normal (a rigid constraint or a compliant wall)."""

    owner = "the surface adapter (force loop)"

    force_kp: float | None = number(
        None, unit="N/N", help="proportional force gain k_p (k_f on a wall)", low=0.0,
        auto="0 on a constraint (the integral does it), 1 on a wall",
    )  # fmt: skip
    force_ki: float | None = number(
        None, unit="1/s", help="integral force gain k_i", low=0.0,
        auto="0.5 / dt on a constraint, (1 + k_f) 10 rad/s on a wall",
    )  # fmt: skip
    force_learning: float = number(
        0.5, unit="1", help="beta_f of the force memory m_{k+1} = m_k + beta_f (force "
        "feedback); 0 learns no force", low=0.0, high=2.0, high_open=True,
    )  # fmt: skip
    normal_damping: float | None = number(
        None, unit="N s/m", help="D_n along a wall's normal", low=0.0,
        auto="2 sqrt((1 + k_f) K_e Lambda), at most 0.5 Lambda / dt",
    )  # fmt: skip


class _ForceAdapter(OverPlant):
    """What both surface adapters share: the desired force, the loop's state, the memory."""

    Options = ForceLoopOptions
    options: ForceLoopOptions
    #: set by each adapter's reset: the desired force (steps + 1, m), N; the force loop's
    #: gains; the force memory m_k (steps, m), N.
    force_desired: np.ndarray
    kp: float | np.ndarray
    ki: float | np.ndarray
    memory_force: np.ndarray
    memory_fields = ("memory_force",)

    def reset(self, task: Task) -> None:
        """As OverPlant's; the whole beta_f again."""
        self.force_rate = 1.0  # the share of beta_f applied (back_off_outer lowers it)
        super().reset(task)

    def desired_force(self, task: Task, m: int) -> np.ndarray:
        """(steps + 1, m) desired force, N (zero when the task gives none)."""
        steps = task.trajectory.steps
        if task.force is None:
            return np.zeros((steps + 1, m))
        force = np.asarray(task.force, float)
        if force.shape != (steps + 1, m):
            raise ReplearnError(
                f"the desired force must be (steps + 1, m) = ({steps + 1}, {m}); got {force.shape}."
            )
        return force

    def begin(self, index: int) -> None:
        """The integral starts at 0; room for this trial's force feedback."""
        m = self.force_desired.shape[1]
        self.integral = np.zeros(m)
        self.correction = np.zeros((self.task.trajectory.steps, m))

    def feedback(self, i: int, measured: np.ndarray | None) -> np.ndarray:
        """k_p e + c at sample i (e = desired - measured); 0 at t_0 (answers no command)."""
        if measured is None:
            raise ReplearnError(
                f"'{self.name}' over a surface needs the contact force measured; this plant "
                "does not measure it."
            )
        e = self.force_desired[i] - measured if i > 0 else np.zeros_like(self.integral)
        self.integral = self.integral + self.ki * self.task.dt * e
        out = self.kp * e + self.integral
        self.correction[i] = out
        return out

    def learn_outer(self, trial: Trial) -> None:
        """m_{k+1}(t) = m_k(t) + beta_f (force feedback of trial k)(t)."""
        self.memory_force = self.memory_force + (
            self.options.force_learning * self.force_rate * self.correction
        )

    def back_off_outer(self, factor: float) -> bool:
        """beta_f of the force memory times ``factor``."""
        self.force_rate = self.force_rate * factor
        return True

    def summary_outer(self) -> dict[str, float]:
        """The RMS force feedback and force memory, N."""
        return {
            "rms_force_feedback": float(np.sqrt(np.mean(self.correction**2))),
            "rms_force_memory": float(np.sqrt(np.mean(self.memory_force**2))),
        }

    def record(self) -> LawRecord:
        """As OverPlant's; the force at t_0 (before any command) is left out of the metrics."""
        mask = np.ones(self.task.trajectory.steps + 1, bool)
        mask[0] = False
        return dataclasses.replace(super().record(), force_mask=mask)


class OverConstraint(_ForceAdapter):
    """A rigid law on a holonomic constraint: tau along it, lambda_d + PI(lambda) normal to it.

    Options: :class:`ForceLoopOptions`.
    """

    part = "constraint's projection and force loop"
    plants = (ConstrainedPlant,)

    def setup(self, task: Task) -> None:
        """The constraint on the model, the desired multiplier, the gains."""
        constraint = task.plant_spec(Constraint, self.name, "--constraint")  # type: ignore[type-abstract]
        self.constraint = constraint.with_robot(task.model)
        self.force_desired = self.desired_force(task, self.constraint.m)
        o = self.options
        self.kp = 0.0 if o.force_kp is None else float(o.force_kp)
        self.ki = CONSTRAINT_INTEGRAL_DT / task.dt if o.force_ki is None else float(o.force_ki)
        self.memory_force = np.zeros((task.trajectory.steps, self.constraint.m))
        self.commanded = np.zeros((task.trajectory.steps, self.constraint.m))

    def learn_outer(self, trial: Trial) -> None:
        """m_{k+1}(t) = m_k(t) + beta_f c_k(t + dt): the feedback one sample later.

        On a rigid constraint the force read at t_{i+1} answers the command held from t_i,
        so the feedback at t_{i+1} (c_k = k_p e + the integral) is the first to answer the
        memory at t_i; the feedback at t_N, after the last command, is made from the last
        force read. Learning c_k(t) at t itself would never learn the command at t_0 and
        would sum the force error at t_1, which no memory at t_1 changes (docs/readings.md).
        """
        if trial.force is None:
            raise ReplearnError(
                f"trial {trial.index} measured no force: '{self.name}' needs it on a constraint."
            )
        m = self.force_desired.shape[1]
        e_end = self.force_desired[-1] - trial.force[-1, :m]
        last = self.kp * e_end + self.integral + self.ki * self.task.dt * e_end
        later = np.vstack([self.correction[1:], last[None, :]])
        self.memory_force = self.memory_force + (
            self.options.force_learning * self.force_rate * later
        )

    def model_force(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, Any]:
        """(lambda the model predicts under u, J) at (q, q')."""
        model = self.task.model
        _, J, drift = self.constraint.evaluate(q, v)
        Minv_Jt = np.linalg.solve(model.mass_matrix(q), J.T)
        a_free = np.linalg.solve(model.mass_matrix(q), u - model.nonlinear_effects(q, v))
        S = J @ Minv_Jt
        return np.linalg.solve(S, -drift - J @ a_free), J

    def to_plant(
        self, i: int, y: Measurement, fb: np.ndarray, ff: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """u = tau + J^T (lambda~(tau) - lambda_c), split into feedback and feedforward."""
        lam_tau, J = self.model_force(y.q, y.v, fb + ff)
        correction = self.feedback(i, y.force)
        feedforward_force = self.force_desired[i] + self.memory_force[i]
        self.commanded[i] = feedforward_force + correction
        # The force terms: -J^T lambda_d (and the memory) is feedforward, the rest feedback.
        return fb + J.T @ (lam_tau - correction), ff - J.T @ feedforward_force


class OverWall(_ForceAdapter):
    """A rigid law on a compliant wall: tau along it, F_d + PI(F) and damping into it.

    Options: :class:`ForceLoopOptions`.
    """

    part = "wall's projection and force loop"
    plants = (ContactPlant,)

    def setup(self, task: Task) -> None:
        """The wall, the frame, the desired force, the gains."""
        contact = task.plant_spec(WallContact, self.name, "--wall")
        self.wall, self.frame = contact.wall, contact.frame
        self.force_desired = self.desired_force(task, 1)
        o = self.options
        self.kp = 1.0 if o.force_kp is None else float(o.force_kp)
        self.ki = (
            (1.0 + self.kp) * WALL_FORCE_BANDWIDTH if o.force_ki is None else float(o.force_ki)
        )
        tr = task.trajectory
        steps = tr.steps
        self.normal_velocity_desired = np.array(
            [self.normal_row(tr.q[i]) @ tr.v[i] for i in range(steps)]
        )
        self.memory_force = np.zeros((steps, 1))

    def normal_row(self, q: np.ndarray) -> np.ndarray:
        """J_n = n^T J_p of the touching frame on the model, (dof,)."""
        return self.wall.normal @ self.task.model.frame_jacobian(q, self.frame)[:3]

    def to_plant(
        self, i: int, y: Measurement, fb: np.ndarray, ff: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """u = tau + J_n^T (F_c - Lambda J_n M~^-1 (tau - h~)), F_c of docs/readings.md."""
        model = self.task.model
        Jn = self.normal_row(y.q)
        M = model.mass_matrix(y.q)
        Minv_Jn = np.linalg.solve(M, Jn)
        mass = 1.0 / float(Jn @ Minv_Jn)
        tau = fb + ff
        accel = float(Minv_Jn @ (tau - model.nonlinear_effects(y.q, y.v)))  # J_n M^-1 (tau - h)
        if self.options.normal_damping is None:
            damping = 2.0 * np.sqrt((1.0 + self.kp) * self.wall.stiffness * mass)
            damping = min(damping, MAX_DAMPING_DT * mass / self.task.dt)
        else:
            damping = self.options.normal_damping
        rate = float(Jn @ y.v) - self.normal_velocity_desired[i]
        correction = float(self.feedback(i, y.force)[0])
        feedforward_force = float(self.force_desired[i, 0] + self.memory_force[i, 0])
        fb_normal = correction - damping * rate - mass * accel
        return fb + Jn * fb_normal, ff + Jn * feedforward_force
