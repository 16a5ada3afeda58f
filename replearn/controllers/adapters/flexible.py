"""A rigid law over flexible joints: Spong's singular-perturbation (composite) control.

Readings of the thesis, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.adapters.flexible).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from replearn.controllers.adapters.base import OverPlant
from replearn.controllers.base import Task
from replearn.controllers.flexible_common import (
    JointKnowledgeOptions,
    check_motor_measured,
    joint_knowledge,
)
from replearn.model.gains import per_joint
from replearn.motion.reference import Reference
from replearn.options import Gain, joints, number
from replearn.plants.base import Measurement
from replearn.plants.flexible import FlexibleJoints, FlexiblePlant

#: the default fast mode times dt (our choice: 250 rad/s at dt = 1 ms).
FAST_MODE_DT = 0.25
#: the fast mode's damping ratio (our choice).
FAST_DAMPING = 0.7
#: K_v dt / J at most (our choice, as the ch. 6 laws' motor loop).
MAX_VELOCITY_GAIN = 0.5


@dataclass(frozen=True)
class MotorLoopOptions(JointKnowledgeOptions):
    """The fast loop that carries a rigid law's torque through the springs (Spong 1987)."""

    owner = "the flexible-joint adapter (motor torque loop)"

    torque_gain: Gain | None = joints(
        None, unit="1", help="K_T, the spring-torque feedback gain", low=0.0, low_open=False,
        auto="fast_bandwidth^2 J / K - 1, at least 0",
    )  # fmt: skip
    spring_damping: Gain | None = joints(
        None, unit="N m s/rad", help="K_v of K_v (q' - theta'), Spong's fast damping",
        low=0.0, low_open=False, auto="2 0.7 J w_f, at most 0.5 J / dt",
    )  # fmt: skip
    fast_bandwidth: float | None = number(
        None, unit="rad/s", help="where the default gains put the fast (spring) mode",
        low=0.0, low_open=True, auto="0.25 / dt",
    )  # fmt: skip


def fast_loop_gains(
    stiffness: np.ndarray, motor_inertia: np.ndarray, dt: float, fast_bandwidth: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """Default (K_T, K_v) per joint from K (N m/rad), J (kg m^2) and dt (docs/readings.md)."""
    w = FAST_MODE_DT / dt if fast_bandwidth is None else fast_bandwidth
    kt = np.maximum(0.0, w * w * motor_inertia / stiffness - 1.0)
    wf = np.sqrt(stiffness * (1.0 + kt) / motor_inertia)
    kv = np.minimum(2 * FAST_DAMPING * motor_inertia * wf, MAX_VELOCITY_GAIN * motor_inertia / dt)
    return kt, kv


class OverFlexible(OverPlant):
    """A rigid law over flexible joints: slow torque, fast spring-torque loop (Spong 1987).

    Options: :class:`MotorLoopOptions` (K and J default to the plant's FlexibleJoints).
    """

    part = "motor torque loop (Spong's composite control)"
    plants = (FlexiblePlant,)
    Options = MotorLoopOptions
    options: MotorLoopOptions

    def setup(self, task: Task) -> None:
        """K, J, D and the fast gains; the reduced model with J_eff as armature."""
        o, n = self.options, task.model.dof
        self.stiffness, self.motor_inertia = joint_knowledge(
            task, o.stiffness, o.motor_inertia, f"{self.name} over flexible joints"
        )
        known = task.plant if isinstance(task.plant, FlexibleJoints) else None
        self.motor_damping = np.zeros(n) if known is None else np.asarray(known.damping, float)
        kt, kv = fast_loop_gains(self.stiffness, self.motor_inertia, task.dt, o.fast_bandwidth)
        self.kt = (
            kt
            if o.torque_gain is None
            else per_joint(o.torque_gain, n, "torque_gain", allow_zero=True)
        )
        self.kv = (
            kv
            if o.spring_damping is None
            else per_joint(o.spring_damping, n, "spring_damping", allow_zero=True)
        )
        self.effective_inertia = self.motor_inertia / (1.0 + self.kt)
        model = pin.Model(task.model.model)
        model.armature = model.armature + self.effective_inertia
        self.reduced_model = task.model.copy_with(model, f"{task.model.name} (+J/(1+K_T))")

    def inner_task(self, task: Task) -> Task:
        """The rigid task on the reduced model (the motors' inertia as armature)."""
        return Task(Reference(task.trajectory), self.reduced_model, None)

    def to_plant(
        self, i: int, y: Measurement, fb: np.ndarray, ff: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """u = tau_s + K_T (tau_s - K (theta - q)) + K_v (q' - theta') + D theta'."""
        check_motor_measured(y, f"{self.name} over flexible joints")
        tau = fb + ff
        spring = self.stiffness * (y.motor_q - y.q)
        fast = (
            self.kt * (tau - spring) + self.kv * (y.v - y.motor_v) + self.motor_damping * y.motor_v
        )
        return fb + fast, ff
