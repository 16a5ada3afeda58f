"""Neural learning control of motion, thesis chapter 8: a teacher, then PD plus a learned model.

The scheme of figs. 8.1-8.2, on any robot:

- trial 1 is the teacher trial: computed torque (8.8) on the nominal model, with its own PD
  (8.5)-(8.7) (:class:`replearn.controllers.computed_torque.ComputedTorque`);
- after each trial the network (chapter 7) is retrained as an inverse-dynamics model on that
  trial's data: inputs the measured q and q' and the desired q'' (the measured acceleration is
  not available, section 8.4), target the torque applied, u. Each retraining continues from
  the previous weights (a warm start);
- in the next trial the network's output along the desired motion, N(q_d, q_d', q_d''), is
  the feedforward beside a PD loop. It is computed once before the trial starts (the thesis:
  "calculated beforehand off-line"), so the weights are fixed within a trial and only the PD
  runs on line.

What the thesis leaves open, and our choices:

- the PD of the learning trials: kp = w^2 m_i, kd = 2 w m_i with m_i the largest inertia
  joint i sees in the model along the motion
  (:func:`replearn.gains.inertia_along`; :func:`replearn.gains.default_pd`'s
  formula), w = 15 rad/s (:data:`DEFAULT_BANDWIDTH`);
- the teacher's gains: (8.7) with the same w on every joint;
- the training effort per trial: ``teacher_epochs`` = 60 epochs of the modified algorithm
  after the teacher trial, then ``epochs`` = 20 per trial with the step constant of (7.20)
  lowered to ``alpha`` = 0.3: with the default alpha = 1 every warm start would begin with a
  hidden-layer step of fixed length 1, which throws away part of what was learnt;
- at most ``samples`` = 1000 training samples per trial (every 2nd sample of a 2 s trial at
  1 ms): it halves the training time; every 4th sample was measurably worse on the thesis
  case;
- zero-phase low-pass filtering of the training data, inputs and targets (``smooth`` = 10 Hz,
  2nd-order Butterworth run forwards and backwards). Training happens between trials, so a
  non-causal filter is available. Without it measurement noise defeats the scheme: the
  command of a trial is the controller's own law, u = N(q_d) - kp (q_m - q_d) - kd (q_m' -
  q_d'), a function of the *measured* state; with noisy q_m the network learns that law (the
  slope -kp across the cloud of noisy samples around the path) instead of the robot, and its
  output along q_d gives back the last feedforward: little is learnt. On the thesis case with
  the thesis's 5 % / 10 % noise the sum of |e| fell only from 155 to about 95 (trials 2-9)
  unfiltered; filtered it falls to 16, the level the same PD reaches with the exact inverse
  dynamics under the same noise. The filter keeps the motion (the ch. 8 motion is below 1 Hz,
  the PD's closed loop at 2.4 Hz); 5 Hz and 20 Hz did worse. ``smooth=0`` trains on the raw
  data, as the thesis does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.controllers.computed_torque import ComputedTorque
from replearn.equations import expand
from replearn.errors import ReplearnError
from replearn.filters import low_pass
from replearn.gains import inertia_along, per_joint
from replearn.nn import TRAINERS, Network, TrainReport, train
from replearn.options import Gain, Options, integer, integers, joints, number, word
from replearn.plants.base import Measurement
from replearn.plants.contact import ContactPlant
from replearn.plants.flexible import FlexiblePlant
from replearn.trial import Trial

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
    trial k's (measured q, q', desired q'') -> u (fig. 8.2). See the module docstring for the
    choices that are ours. Options: :class:`NeuralOptions` (the thesis's 6-25-35-2 network
    on a two-link arm by default; the first training uses the trainer's default alpha 1).
    """

    name = "neural"
    memory = ("network", "trained", "trainings", "last_report")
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
        self.last_report = train(self.network, X, Y, **settings)
        self.trained = True
        self.trainings += 1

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

    def record(self) -> dict[str, Any]:
        """Per trial: where the feedforward came from and how well its network fits.

        The wall-clock training time is not recorded (two runs of the same seed must give the
        same bytes): it stays in ``self.last_report.seconds`` (:class:`TrainReport`), which
        is never serialised.
        """
        if self.teaching:
            return {"summary": {"feedforward": "teacher"}}
        rep = self.last_report
        assert rep is not None
        return {
            "summary": {
                "feedforward": "network",
                "train_nmse": rep.final_mse,
                "train_epochs": rep.epochs,
            }
        }


def network_inputs(q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The network's input rows [q, q', q''], (samples, 3 dof)."""
    return np.hstack([q, v, a])
