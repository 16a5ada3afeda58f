"""Task-space inverse dynamics with force feedback on the nominal model: the ch. 9 teacher.

Readings of the thesis, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.task_space_teacher).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.errors import ReplearnError
from replearn.model.gains import per_joint
from replearn.model.robot import Robot
from replearn.options import Options, expand, number
from replearn.plants.base import Measurement
from replearn.plants.contact import ContactPlant, WallContact, normal_mass
from replearn.plants.rigid import RigidPlant


def task_directions(model: Robot, frame: str, q: np.ndarray) -> np.ndarray:
    """Orthonormal world directions (3, m) the frame's position can move in at q."""
    U, s, _ = np.linalg.svd(model.frame_jacobian(q, frame)[:3])
    return U[:, : int(np.sum(s > 1e-6 * max(s[0], 1e-12)))]


def force_gain(damping: float, stiffness: float, dt: float) -> float:
    """A P force gain (N/N) that keeps a sampled force loop on a wall damped: at most 1.

    A force feedback computed at t_i and held over the step acts on average dt/2 late; on a
    wall of stiffness K_e this adds -kf K_e dt / 2 of damping (N s/m) along the normal. We
    take kf = min(1, c / (K_e dt)) with c the damping the position loop gives along the
    normal (N s/m), which spends half of it (our choice). On a soft wall this is 1; on a
    stiff one the force is held by the position loop and the wall more than by kf.
    """
    return float(min(1.0, damping / (stiffness * dt)))


@dataclass(frozen=True)
class TaskSpaceOptions(Options):
    """The task-space PD (8.7) of f and the force feedback gain of (9.16)."""

    owner = "controller 'task-space'"

    kp: float | None = number(
        None, unit="1/s^2", help="task-space position gain (acceleration per m)",
        equation="(9.15)", low=0.0, low_open=True, auto="bandwidth^2",
    )  # fmt: skip
    kv: float | None = number(
        None, unit="1/s", help="task-space velocity gain", equation="(9.15)", low=0.0,
        low_open=True, auto="2 bandwidth (critically damped, (8.7))",
    )  # fmt: skip
    kf: float | None = number(
        None, unit="N/N", help="force feedback gain along the wall's normal, >= -1 (-1 "
        "compensates the measured force, as (9.16) prints)", equation="(9.16)", low=-1.0,
        auto="force_gain(): at most 1, damped at dt",
    )  # fmt: skip
    bandwidth: float = number(10.0, unit="rad/s", help="w", low=0.0, low_open=True)


class TaskSpaceTeacher(Controller):
    """u = J^T (D f + H + n (F_d + kf (F_d - F))) (9.16), on the nominal model.

    The feedforward part is the law at the desired acceleration and force (f = X_d'',
    F = F_d); the feedback part is the PD of f and the force feedback.
    Options: :class:`TaskSpaceOptions`.
    """

    name = "task-space"
    summary = "task-space inverse dynamics with force feedback, nominal model (9.8)-(9.16)"
    plants = (ContactPlant, RigidPlant)

    equations = expand("(9.6)-(9.16)")
    Options = TaskSpaceOptions
    options: TaskSpaceOptions

    def reset(self, task: Task) -> None:
        """Task directions, gains, and the desired X, X', X'' and force along the motion."""
        super().reset(task)
        model, tr, o = task.model, task.trajectory, self.options
        w = o.bandwidth
        self.kp = float(per_joint(w**2 if o.kp is None else o.kp, 1, "kp")[0])
        self.kv = float(per_joint(2 * w if o.kv is None else o.kv, 1, "kv")[0])
        contact = task.plant if isinstance(task.plant, WallContact) else None
        self.frame = contact.frame if contact else model.ee_frame
        self.E = task_directions(model, self.frame, tr.q[0])
        m = self.E.shape[1]
        wall = contact.wall if contact else None
        self.normal = np.zeros(m) if wall is None else self.E.T @ wall.normal
        if wall is not None and np.linalg.norm(self.normal) < 0.5:
            raise ReplearnError(
                f"{model.name}: the frame '{self.frame}' cannot move along the wall's normal "
                f"{np.round(wall.normal, 3).tolist()} (it moves in "
                f"{np.round(self.E.T, 3).tolist()}); put the wall across its motion."
            )
        if o.kf is not None:
            self.kf = float(o.kf)
        elif wall is None:
            self.kf = 0.0
        else:
            damping = normal_mass(model, self.frame, tr.q[0], wall.normal) * self.kv
            self.kf = force_gain(damping, wall.stiffness, task.dt)
        steps = tr.steps + 1
        self.force_desired = (
            np.zeros(steps) if task.force is None else np.asarray(task.force, float)[:, 0]
        )
        self.X = np.empty((steps, m))
        self.Xv = np.empty((steps, m))
        self.Xa = np.empty((steps, m))
        for i in range(steps):
            J = self.E.T @ model.frame_jacobian(tr.q[i], self.frame)[:3]
            self.X[i] = self.E.T @ model.frame_position(tr.q[i], self.frame)
            self.Xv[i] = J @ tr.v[i]
            drift = self.E.T @ model.frame_drift(tr.q[i], tr.v[i], self.frame)[:3]
            self.Xa[i] = J @ tr.a[i] + drift
        self._joint_kp = np.full(model.dof, self.kp)
        self._joint_kv = np.full(model.dof, self.kv)

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """(9.16) split into feedback (PD of f, force feedback) and feedforward (the rest)."""
        model, tr, E = self.task.model, self.task.trajectory, self.E
        q, v = y.q, y.v
        M = model.mass_matrix(q)
        h = model.nonlinear_effects(q, v)
        J = E.T @ model.frame_jacobian(q, self.frame)[:3]
        drift = E.T @ model.frame_drift(q, v, self.frame)[:3]
        X = E.T @ model.frame_position(q, self.frame)
        Minv = np.linalg.inv(M)
        D = np.linalg.inv(J @ Minv @ J.T)  # (9.14); = J^-T M J^-1 for a square J
        f_fb = self.kv * (self.Xv[i] - J @ v) + self.kp * (self.X[i] - X)
        fd = self.force_desired[i]
        measured = 0.0 if y.force is None else float(y.force[0])
        ff = J.T @ (D @ (self.Xa[i] - drift) + self.normal * fd) + h
        fb = J.T @ (D @ f_fb + self.normal * (self.kf * (fd - measured)))
        if J.shape[0] < model.dof:
            # Null space of the task on a redundant robot (our extension, see the module).
            Nt = np.eye(model.dof) - J.T @ (D @ J @ Minv)
            ff = ff + Nt @ (M @ tr.a[i])
            e, ev = q - tr.q[i], v - tr.v[i]
            fb = fb + Nt @ (M @ (-self._joint_kv * ev - self._joint_kp * e))
        return fb, ff
