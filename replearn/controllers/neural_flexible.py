"""Neural learning control of flexible-joint robots, thesis chapter 10 (figs. 10.1-10.2).

Readings of the thesis, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.neural_flexible).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.controllers.flexible_common import JointKnowledgeOptions, joint_knowledge
from replearn.controllers.neural import DEFAULT_BANDWIDTH, NeuralLearning, NeuralOptions
from replearn.core.trial import Trial
from replearn.errors import ReplearnError
from replearn.model.gains import inertia_along, per_joint, spring_damping
from replearn.model.robot import Robot
from replearn.motion.trajectory import Trajectory
from replearn.nn import Network
from replearn.options import Gain, expand, integers, joints, number
from replearn.plants.base import Measurement
from replearn.plants.flexible import FlexiblePlant

#: hidden layer widths of the thesis's network N_{8,20,40,2} (section 10.4).
THESIS_HIDDEN = (20, 40)


class FlexibleTeacher(Controller):
    """u = (M~(q1) + J) v' + C~(q1, q1') q1' + g~(q1) + Kv (q1' - q2') (10.2)-(10.3).

    v' = q_d'' + kd (q_d' - q1') + kp (q_d - q1) (8.5) with (8.7)'s gains. Feedforward is the
    computed torque at v' = q_d''; feedback is the PD part and the spring damping. Used by
    :class:`NeuralFlexible` for its first trial (it has no ``--controller`` name of its own).

    Args:
        stiffness: K per joint, N m/rad.
        motor_inertia: J per joint, kg m^2.
        kv: Kv per joint, N m s/rad; default :func:`spring_damping` at the task's dt.
        bandwidth: w of kp = w^2, kd = 2 w (8.7), rad/s.
    """

    plants = (FlexiblePlant,)

    def __init__(
        self,
        stiffness: np.ndarray,
        motor_inertia: np.ndarray,
        kv: Gain | None = None,
        bandwidth: float = DEFAULT_BANDWIDTH,
    ) -> None:
        self.stiffness = np.asarray(stiffness, float)
        self.motor_inertia = np.asarray(motor_inertia, float)
        self._kv, self.bandwidth = kv, float(bandwidth)

    def reset(self, task: Task) -> None:
        """Gains per joint."""
        super().reset(task)
        n, w = task.model.dof, self.bandwidth
        self.kp = np.full(n, w * w)
        self.kd = np.full(n, 2.0 * w)
        self.kv = (
            spring_damping(self.stiffness, self.motor_inertia, task.dt)
            if self._kv is None
            else per_joint(self._kv, n, "kv", allow_zero=True)
        )

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """(10.2)-(10.3) split into feedback and feedforward."""
        if y.motor_v is None:
            raise ReplearnError("the flexible-joint teacher needs the motor velocities.")
        tr, model = self.task.trajectory, self.task.model
        M = model.mass_matrix(y.q)
        M[np.diag_indices_from(M)] += self.motor_inertia
        pd = -self.kp * (y.q - tr.q[i]) - self.kd * (y.v - tr.v[i])
        fb = M @ pd + self.kv * (y.v - y.motor_v)
        ff = M @ tr.a[i] + model.nonlinear_effects(y.q, y.v)
        return fb, ff


@dataclass(frozen=True)
class NeuralFlexibleOptions(NeuralOptions, JointKnowledgeOptions):
    """The ch. 8 law's options (the thesis's 8-20-40-2 network, data filtered at 5 Hz), K, J, Kv.

    ``kp`` and ``kd`` default to w^2 (M~_ii + J_i) and 2 w (M~_ii + J_i), M~_ii the largest
    along the motion; ``bandwidth`` is also the teacher's w.
    """

    owner = "controller 'neural-flexible'"

    hidden: tuple[int, ...] = integers(
        THESIS_HIDDEN, help="widths of the hidden layers (the network is 4 dof, *hidden, dof)",
        low=1,
    )  # fmt: skip
    smooth: float = number(
        5.0, unit="Hz", help="cutoff of the zero-phase low-pass of the training data; 0: raw",
        low=0.0,
    )  # fmt: skip
    kv: Gain | None = joints(
        None, unit="N m s/rad", help="spring damping Kv, in every trial", equation="(10.2)",
        low=0.0, low_open=False, auto="spring_damping(): 2 sqrt(K J), at most 0.5 J / dt",
    )  # fmt: skip


class NeuralFlexible(NeuralLearning):
    """u_k = N_{k-1}(q_d, q_d', q2_d', q_d'') - kp e - kd e' + Kv (q1' - q2') (fig. 10.1).

    Trial 1 is the teacher (10.2)-(10.3). See docs/readings.md for our choices.
    Options: :class:`NeuralFlexibleOptions`.
    """

    name = "neural-flexible"
    summary = (
        "neural learning control of flexible joints: teacher (10.2)-(10.3), then link PD, "
        "spring damping and an MLP feedforward with the motor velocity as input (fig. 10.1)"
    )
    plants = (FlexiblePlant,)
    plant_reason = "its network takes the motor velocity, its teacher is (10.2)"

    equations = expand("(10.1)-(10.6)")
    Options = NeuralFlexibleOptions  # type: ignore[assignment]  # a subclass of NeuralOptions
    options: NeuralFlexibleOptions

    def reset(self, task: Task) -> None:
        """As the ch. 8 law, with the motor velocity input, the spring damping and (10.2)."""
        o = self.options
        stiffness, motor_inertia = joint_knowledge(task, o.stiffness, o.motor_inertia, self.name)
        self.teacher = FlexibleTeacher(stiffness, motor_inertia, o.kv, o.bandwidth)
        super().reset(task)
        tr, model, n = task.trajectory, task.model, task.model.dof
        self.stiffness, self.motor_inertia = stiffness, motor_inertia
        self.kv = self.teacher.kv
        # The PD sees the links and the motors together (the rigid limit M + J), as (10.3).
        w, inertia = o.bandwidth, inertia_along(model, tr.q) + motor_inertia
        self.kp = w * w * inertia if o.kp is None else self.kp
        self.kd = 2 * w * inertia if o.kd is None else self.kd
        self.network = Network((4 * n, *o.hidden, n), seed=o.seed)
        self.motor_velocity_desired = desired_motor_velocity(model, tr, stiffness)
        # q_d' - q2_d': the spring damping acts on the deflection rate's departure from it.
        self.deflection_rate = tr.v - self.motor_velocity_desired
        self.desired_inputs = network_inputs(
            tr.q[:-1], tr.v[:-1], self.motor_velocity_desired[:-1], tr.a[:-1]
        )

    def table_command(self) -> None:
        """None: the command reads more than the link PD and a table."""
        return None

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """Teacher trial: (10.2). Afterwards link PD and spring damping, network feedforward."""
        if self.teaching:
            return self.teacher.command(i, y)
        if y.motor_v is None:
            raise ReplearnError(f"'{self.name}' needs the motor velocities: a flexible plant.")
        fb, ff = super().command(i, y)
        return fb + self.kv * (y.v - y.motor_v - self.deflection_rate[i]), ff

    def training_data(self, trial: Trial) -> tuple[np.ndarray, np.ndarray]:
        """Inputs (measured link q, q', motor q', desired q'') and targets u (fig. 10.2)."""
        if trial.motor_v is None:
            raise ReplearnError(
                f"trial {trial.index} measured no motor velocity: '{self.name}' needs a "
                "flexible plant."
            )
        X, Y = super().training_data(trial)
        n = self.task.model.dof
        motor_v = self.measured_signal(trial.motor_v, trial)
        return network_inputs(X[:, :n], X[:, n : 2 * n], motor_v, X[:, 2 * n :]), Y


def network_inputs(q: np.ndarray, v: np.ndarray, motor_v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The network's input rows [link q, link q', motor q', q''], (samples, 4 dof)."""
    return np.hstack([q, v, motor_v, a])


def desired_motor_velocity(
    model: Robot, trajectory: Trajectory, stiffness: np.ndarray
) -> np.ndarray:
    """q2_d' = d/dt [q_d + K^-1 (M~ q_d'' + C~ q_d' + g~)], rad/s, (steps + 1, dof).

    The motor motion that holds the link on q_d according to the link equation of (10.1) on
    the model; the time derivative is a second-order central difference.
    """
    tr = trajectory
    tau = np.array([model.inverse_dynamics(tr.q[i], tr.v[i], tr.a[i]) for i in range(len(tr.t))])
    return tr.v + np.gradient(tau, tr.dt, axis=0, edge_order=2) / stiffness
