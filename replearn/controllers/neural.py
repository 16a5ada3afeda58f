"""Neural learning control of motion, thesis chapter 8: a teacher, then PD plus a learned model.

Readings of the thesis, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.neural).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from replearn.controllers.base import Controller, TableCommand, Task
from replearn.controllers.computed_torque import ComputedTorque
from replearn.controllers.qfilter import low_pass
from replearn.core.trial import LawRecord, Trial
from replearn.errors import ReplearnError
from replearn.model.gains import inertia_along, per_joint
from replearn.nn import TRAINERS, Network, TrainReport, train
from replearn.options import Gain, Options, expand, integer, integers, joints, number, word
from replearn.plants.base import Measurement
from replearn.plants.contact import ContactPlant
from replearn.plants.flexible import FlexiblePlant

#: hidden layer widths of the thesis's network N_{6,25,35,2} (section 8.4).
THESIS_HIDDEN = (25, 35)

#: w of the teacher's gains (8.7) and of the default PD, rad/s (our choice; the thesis gives
#: none). 15 rather than 10, as for the two-mode law: on the Kinova, whose wrist has a
#: gravity stiffness close to 10 rad/s, the error bounced over 9 trials at 10 and falls
#: steadily at 15; on the thesis case trial 9 is also better (abs-sum error 1.1 against 2.3).
DEFAULT_BANDWIDTH = 15.0


@dataclass(frozen=True)
class NeuralOptions(Options):
    """The network, its training between trials, and the PD of the learning trials."""

    owner = "controller 'neural'"

    hidden: tuple[int, ...] = integers(
        THESIS_HIDDEN, help="widths of the hidden layers (the network is 3 dof, *hidden, dof)",
        low=1,
    )  # fmt: skip
    method: str = word(
        "modified", tuple(TRAINERS), help="trainer of replearn.nn: the thesis's modified "
        "algorithm (7.3), backprop (7.5) or momentum (7.19)",
    )  # fmt: skip
    epochs: int = integer(20, help="training epochs after each learning trial", low=1)
    teacher_epochs: int = integer(60, help="training epochs after the teacher trial", low=1)
    alpha: float = number(
        0.3, unit="1", help="step constant of the warm starts (modified method only)",
        equation="(7.20)", low=0.0,
    )  # fmt: skip
    samples: int = integer(1000, help="at most this many samples of a trial are trained on", low=10)
    smooth: float = number(
        10.0, unit="Hz", help="cutoff of the zero-phase low-pass of the training data; 0: raw",
        low=0.0,
    )  # fmt: skip
    kp: Gain | None = joints(
        None, unit="N m/rad", help="PD position gain of the learning trials",
        auto="bandwidth^2 m_i, m_i the largest inertia along the motion",
    )  # fmt: skip
    kd: Gain | None = joints(
        None, unit="N m s/rad", help="PD velocity gain of the learning trials",
        auto="2 bandwidth m_i",
    )  # fmt: skip
    bandwidth: float = number(
        DEFAULT_BANDWIDTH, unit="rad/s", help="w of the teacher's gains and of the default PD",
        equation="(8.7)", low=0.0, low_open=True,
    )  # fmt: skip
    seed: int = integer(0, help="seeds the initial weights and the trainers' order", low=0)


class NeuralLearning(Controller):
    """u_k = -kp e_k - kd e_k' + N_{k-1}(q_d, q_d', q_d''), N retrained after every trial.

    Trial 1 is computed torque (8.8) on the nominal model; N_k is the network after training on
    trial k's (measured q, q', desired q'') -> u (fig. 8.2). See docs/readings.md for the
    choices that are ours. Options: :class:`NeuralOptions` (the thesis's 6-25-35-2 network
    on a two-link arm by default; the first training uses the trainer's default alpha 1).
    """

    name = "neural"
    not_checkable = "its update trains a neural network, not a linear map of the error"
    memory_fields = ("network", "trained", "trainings", "last_report")
    variants = {FlexiblePlant: "neural-flexible", ContactPlant: "neural-force"}
    summary = (
        "neural learning control: computed-torque teacher (8.8), then PD plus an MLP "
        "inverse-dynamics feedforward retrained after each trial (figs. 8.1-8.2, ch. 7)"
    )

    equations = expand("(8.5)-(8.8)", "(7.20)")
    Options = NeuralOptions
    options: NeuralOptions

    def __init__(self, options: NeuralOptions | None = None, **values: Any) -> None:
        """The options (see :class:`~replearn.controllers.base.Controller`) and the teacher."""
        super().__init__(options, **values)
        self.teacher: Controller = ComputedTorque(bandwidth=self.options.bandwidth)

    def reset(self, task: Task) -> None:
        """New network, gains against the model, the desired inputs of the network."""
        super().reset(task)
        tr, n, o = task.trajectory, task.model.dof, self.options
        w, inertia = o.bandwidth, inertia_along(task.model, tr.q)
        self.kp = w * w * inertia if o.kp is None else per_joint(o.kp, n, "kp")
        self.kd = 2 * w * inertia if o.kd is None else per_joint(o.kd, n, "kd")
        self.teacher.reset(task)
        if o.smooth and o.smooth >= 0.5 / tr.dt:
            raise ReplearnError(
                f"smooth = {o.smooth} Hz is at or above the Nyquist frequency "
                f"{0.5 / tr.dt:g} Hz of dt = {tr.dt:g} s; give a lower cutoff, or 0 for none"
            )
        self.network = Network((3 * n, *o.hidden, n), seed=o.seed)
        self.trained = False
        self.last_report: TrainReport | None = None
        self.trainings = 0
        self.desired_inputs = network_inputs(tr.q[:-1], tr.v[:-1], tr.a[:-1])
        self.feedforward: np.ndarray | None = None
        self._q, self._v = tr.q, tr.v
        self.rate = 1.0  # the share of each retraining's change of the weights kept

    def start_trial(self, index: int) -> None:
        """Evaluate the network along the desired motion once: the trial's feedforward."""
        self.feedforward = self.network.predict(self.desired_inputs) if self.trained else None

    @property
    def teaching(self) -> bool:
        """Whether the teacher acts (until the network has been trained once)."""
        return self.feedforward is None

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """Teacher trial: computed torque (8.8). Afterwards PD feedback, network feedforward."""
        if self.feedforward is None:
            return self.teacher.command(i, y)
        fb = -self.kp * (y.q - self._q[i]) - self.kd * (y.v - self._v[i])
        return fb, self.feedforward[i]

    def table_command(self) -> TableCommand | None:
        """The teacher's (computed torque) on trial 1, then the PD and the network's table."""
        if self.feedforward is None:
            return self.teacher.table_command()
        return TableCommand(self.kp, self.kd, self._q, self._v, self.feedforward)

    def learn(self, trial: Trial) -> None:
        """Retrain the network on the trial's (measured q, q', desired q'') -> u (fig. 8.2)."""
        X, Y = self.training_data(trial)
        first, o = not self.trained, self.options
        settings: dict[str, Any] = {
            "method": o.method,
            "epochs": o.teacher_epochs if first else o.epochs,
            "seed": o.seed + self.trainings,
        }
        if o.method == "modified" and not first:
            settings["alpha"] = o.alpha
        before = None if first or self.rate == 1.0 else self.network.copy()
        self.last_report = train(self.network, X, Y, **settings)
        if before is not None:  # a warm start keeps the scaling: the weights can be mixed
            self.network.weights = [
                w0 + self.rate * (w - w0)
                for w0, w in zip(before.weights, self.network.weights, strict=True)
            ]
        self.trained = True
        self.trainings += 1

    def back_off(self, factor: float) -> bool:
        """Keep ``factor`` times as much of each later retraining's change of the weights."""
        self.rate *= factor
        return True

    def training_data(self, trial: Trial) -> tuple[np.ndarray, np.ndarray]:
        """Inputs (measured q, q', desired q'') and targets (u) of a trial, filtered, strided.

        Sample i pairs the state measured at t_i with the command held over [t_i, t_{i+1}).
        """
        q, v, u = (
            self.measured_signal(x, trial) for x in (trial.q_measured, trial.v_measured, trial.u)
        )
        steps = trial.u.shape[0]
        return network_inputs(q, v, trial.desired.a[:steps][:: self.stride(steps)]), u

    def measured_signal(self, x: np.ndarray, trial: Trial) -> np.ndarray:
        """A signal measured over ``trial`` as the network trains on it.

        Its samples at the trial's steps (one per command), low-pass filtered at ``smooth``
        (none if 0) and strided to at most ``samples`` rows (:meth:`stride`).
        """
        steps = trial.u.shape[0]
        x = x[:steps]
        if self.options.smooth:
            x = low_pass(x, self.options.smooth, trial.desired.dt)
        return x[:: self.stride(steps)]

    def stride(self, steps: int) -> int:
        """Every how many samples of a trial of ``steps`` the training data keep one."""
        return max(1, math.ceil(steps / self.options.samples))

    def record(self) -> LawRecord:
        """Per trial: where the feedforward came from and how well its network fits.

        The wall-clock training time is not recorded (two runs of the same seed must give the
        same bytes): it stays in ``self.last_report.seconds`` (:class:`TrainReport`), which
        is never serialised.
        """
        if self.teaching:
            return LawRecord(figures={"feedforward": "teacher"})
        rep = self.last_report
        assert rep is not None
        return LawRecord(
            figures={
                "feedforward": "network",
                "train_nmse": rep.final_mse,
                "train_epochs": rep.epochs,
            }
        )


def network_inputs(q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The network's input rows [q, q', q''], (samples, 3 dof)."""
    return np.hstack([q, v, a])
