"""Neural learning control of force against a compliant surface, thesis chapter 9 (fig. 9.2).

The ch. 8 scheme (:class:`replearn.controllers.neural.NeuralLearning`) with the contact force
as one more input of the network and a P force loop beside the PD:

- trial 1 is the teacher trial: task-space inverse dynamics with force feedback on the
  nominal model, (9.8)-(9.16) (:class:`replearn.controllers.task_space_teacher.TaskSpaceTeacher`);
- after each trial the network is retrained on that trial's (measured q, q', desired q'',
  measured force F) -> u (fig. 9.3: "position, velocity, force and desired acceleration");
  7 inputs on a two-link arm, the thesis's N_{7,25,35,2};
- in the next trial u = N(q_d, q_d', q_d'', F_d) - kp e - kd e' + J^T n kf (F_d - F): the
  network's output along the desired motion and force, computed before the trial, beside a
  PD position loop and a P force loop (fig. 9.2: Kp, Kv, Kf). J^T n maps a force along the
  wall's normal n to joint torques (9.6).

Our choices: the PD is the ch. 8 one (:func:`replearn.model.gains.default_pd`); the force gain kf
(N per N of error) is :func:`replearn.controllers.task_space_teacher.force_gain` with the
damping the PD gives along the normal, so that the force loop sampled at dt stays damped
(it is 1 on a soft wall and smaller on a stiff one). The force is low-pass filtered with
the other training data (see :mod:`replearn.controllers.neural`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from replearn.controllers.base import Task
from replearn.controllers.neural import NeuralLearning, NeuralOptions
from replearn.controllers.task_space_teacher import TaskSpaceTeacher, force_gain
from replearn.core.trial import LawRecord, Trial
from replearn.errors import ReplearnError
from replearn.nn import Network
from replearn.options import expand, number
from replearn.plants.base import Measurement
from replearn.plants.contact import ContactPlant, WallContact

#: smallest scale of the network's force input, N (for a desired force of 0).
FORCE_SCALE_FLOOR = 1.0


@dataclass(frozen=True)
class NeuralForceOptions(NeuralOptions):
    """The ch. 8 law's options and the force gains; ``bandwidth`` is also the teacher's w."""

    owner = "controller 'neural-force'"

    kf: float | None = number(
        None, unit="N/N", help="P force gain along the wall's normal, a finite gain >= 0",
        equation="(9.16)", low=0.0, auto="force_gain() with the PD's damping along the normal",
    )  # fmt: skip
    teacher_kf: float | None = number(
        None, unit="N/N", help="the teacher's force gain (its kf, >= -1)", equation="(9.16)",
        low=-1.0, auto="force_gain()",
    )  # fmt: skip


class NeuralForce(NeuralLearning):
    """u_k = N_{k-1}(q_d, q_d', q_d'', F_d) - kp e - kd e' + J^T n kf (F_d - F) (fig. 9.2).

    Trial 1 is the task-space teacher (9.16). See the module docstring for our choices.
    Options: :class:`NeuralForceOptions`.
    """

    name = "neural-force"
    summary = (
        "neural learning force control: task-space teacher (9.16), then PD, P force "
        "feedback and an MLP feedforward with the force as input (figs. 9.2-9.3)"
    )
    plants = (ContactPlant,)
    plant_reason = "its network and teacher take the force on a compliant wall (ch. 9)"

    equations = expand("(9.6)-(9.16)")
    Options = NeuralForceOptions
    options: NeuralForceOptions

    def __init__(self, options: NeuralForceOptions | None = None, **values: Any) -> None:
        """The options and the task-space teacher."""
        super().__init__(options, **values)
        o = self.options
        self.teacher = TaskSpaceTeacher(bandwidth=o.bandwidth, kf=o.teacher_kf)

    def reset(self, task: Task) -> None:
        """As the ch. 8 law, with the force input, the force gain and the task-space teacher."""
        if task.force is None or not isinstance(task.plant, WallContact):
            raise ReplearnError(
                f"controller '{self.name}' needs a surface and a desired force: run it on a "
                "contact plant (--wall ... [--force N])."
            )
        super().reset(task)
        tr, model, n = task.trajectory, task.model, task.model.dof
        self.wall, self.frame = task.plant.wall, task.plant.frame
        self.force_desired = np.asarray(task.force, float)[:, :1]
        self.network = Network((3 * n + 1, *self.options.hidden, n), seed=self.options.seed)
        self.desired_inputs = np.hstack([self.desired_inputs, self.force_desired[:-1]])
        self.force_scale = max(float(np.max(np.abs(self.force_desired))), FORCE_SCALE_FLOOR)
        if self.options.kf is not None:
            self.kf = float(self.options.kf)
        else:
            # The damping the joint PD gives along the normal: n^T J^-T kd J^-1 n.
            Jn = self.wall.normal @ model.frame_jacobian(tr.q[0], self.frame)[:3]
            Jn_pinv = np.linalg.pinv(Jn[None, :])[:, 0]
            self.kf = force_gain(float(Jn_pinv @ (self.kd * Jn_pinv)), self.wall.stiffness, tr.dt)

    def table_command(self) -> None:
        """None: the command reads more than the link PD and a table."""
        return None

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """Teacher trial: (9.16). Afterwards PD and P force feedback, network feedforward."""
        if self.teaching:
            return self.teacher.command(i, y)
        fb, ff = super().command(i, y)
        if self.kf and y.force is not None:
            Jn = self.wall.normal @ self.task.model.frame_jacobian(y.q, self.frame)[:3]
            fb = fb + Jn * (self.kf * (self.force_desired[i, 0] - float(y.force[0])))
        return fb, ff

    def learn(self, trial: Trial) -> None:
        """Retrain as the ch. 8 law; the force input keeps a scale of at least max |F_d|."""
        if not self.trained:
            X, Y = self.training_data(trial)
            self.network.fit_scaling(X, Y)
            scale = self.network.x_scale
            assert scale is not None  # set by fit_scaling
            scale[-1] = max(scale[-1], self.force_scale)
        super().learn(trial)

    def training_data(self, trial: Trial) -> tuple[np.ndarray, np.ndarray]:
        """The ch. 8 inputs and the measured force beside them; targets u (fig. 9.3)."""
        X, Y = super().training_data(trial)
        if trial.force is None:
            raise ReplearnError(
                f"trial {trial.index} measured no force: '{self.name}' needs a contact plant."
            )
        return np.hstack([X, self.measured_signal(trial.force[:, :1], trial)]), Y

    def record(self) -> LawRecord:
        """The ch. 8 figures and the force gain used."""
        out = super().record()
        gain = (
            self.teacher.kf
            if isinstance(self.teacher, TaskSpaceTeacher) and self.teaching
            else self.kf
        )
        out.figures["force_gain"] = gain
        return out
