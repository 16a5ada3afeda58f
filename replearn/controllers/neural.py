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
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.signal import butter, filtfilt

from replearn.controllers.base import Controller, Task
from replearn.controllers.computed_torque import ComputedTorque
from replearn.errors import ReplearnError
from replearn.gains import inertia_along, per_joint
from replearn.nn import TRAINERS, Network, TrainReport, train
from replearn.nn.training import check_positive
from replearn.plants.base import Measurement
from replearn.plants.contact import ContactPlant
from replearn.plants.flexible import FlexiblePlant
from replearn.trial import Trial

Gain = float | Sequence[float] | None

#: hidden layer widths of the thesis's network N_{6,25,35,2} (section 8.4).
THESIS_HIDDEN = (25, 35)

#: w of the teacher's gains (8.7) and of the default PD, rad/s (our choice; the thesis gives
#: none). 15 rather than 10, as for the two-mode law: on the Kinova, whose wrist has a
#: gravity stiffness close to 10 rad/s, the error bounced over 9 trials at 10 and falls
#: steadily at 15; on the thesis case trial 9 is also better (abs-sum error 1.1 against 2.3).
DEFAULT_BANDWIDTH = 15.0


class NeuralLearning(Controller):
    """u_k = -kp e_k - kd e_k' + N_{k-1}(q_d, q_d', q_d''), N retrained after every trial.

    Trial 1 is computed torque (8.8) on the nominal model; N_k is the network after training on
    trial k's (measured q, q', desired q'') -> u (fig. 8.2). See the module docstring for the
    choices that are ours.

    Args:
        hidden: widths of the hidden layers; the network is (3 dof, *hidden, dof), the thesis's
            6-25-35-2 on a two-link arm.
        method: trainer of :mod:`replearn.nn`: "modified" (the thesis's, section 7.3),
            "backprop" (7.5) or "momentum" (7.19).
        epochs: training epochs after each learning trial (warm start).
        teacher_epochs: training epochs after the teacher trial (from the initial weights).
        alpha: step constant of (7.20) in the warm starts (modified method only; the first
            training uses the trainer's default 1).
        samples: at most this many samples of a trial are trained on (evenly strided).
        smooth: cutoff (Hz) of the zero-phase low-pass filter applied to the training data;
            0 trains on the raw measurements.
        kp, kd: PD gains of the learning trials per joint (N m/rad, N m s/rad); default
            w^2 m_i and 2 w m_i, m_i the largest inertia joint i sees along the motion.
        bandwidth: w of the teacher's gains (8.7) and of the default PD gains, rad/s.
        seed: seeds the initial weights and the trainers' visiting order.
    """

    name = "neural"
    variants = {FlexiblePlant: "neural-flexible", ContactPlant: "neural-force"}
    summary = (
        "neural learning control: computed-torque teacher (8.8), then PD plus an MLP "
        "inverse-dynamics feedforward retrained after each trial (figs. 8.1-8.2, ch. 7)"
    )

    def __init__(
        self,
        hidden: Sequence[int] | int = THESIS_HIDDEN,
        method: str = "modified",
        epochs: int = 20,
        teacher_epochs: int = 60,
        alpha: float = 0.3,
        samples: int = 1000,
        smooth: float = 10.0,
        kp: Gain = None,
        kd: Gain = None,
        bandwidth: float = DEFAULT_BANDWIDTH,
        seed: int = 0,
    ) -> None:
        self.hidden = _widths(hidden)
        if method not in TRAINERS:
            raise ReplearnError(
                f"unknown training method {method!r}; use one of {', '.join(TRAINERS)}"
            )
        self.method = method
        self.epochs = _count("epochs", epochs)
        self.teacher_epochs = _count("teacher_epochs", teacher_epochs)
        self.samples = _count("samples", samples, minimum=10)
        self.alpha = check_positive("alpha", alpha, allow_zero=True)
        self.smooth = check_positive("smooth", smooth, allow_zero=True)
        self.bandwidth = check_positive("bandwidth", bandwidth)
        self.seed = _count("seed", seed, minimum=0)
        self._kp, self._kd = kp, kd
        self.teacher = ComputedTorque(bandwidth=self.bandwidth)

    def reset(self, task: Task) -> None:
        """New network, gains against the model, the desired inputs of the network."""
        super().reset(task)
        tr, n = task.trajectory, task.model.dof
        w, inertia = self.bandwidth, inertia_along(task.model, tr.q)
        self.kp = w * w * inertia if self._kp is None else per_joint(self._kp, n, "kp")
        self.kd = 2 * w * inertia if self._kd is None else per_joint(self._kd, n, "kd")
        self.teacher.reset(task)
        if self.smooth and self.smooth >= 0.5 / tr.dt:
            raise ReplearnError(
                f"smooth = {self.smooth} Hz is at or above the Nyquist frequency "
                f"{0.5 / tr.dt:g} Hz of dt = {tr.dt:g} s; give a lower cutoff, or 0 for none"
            )
        self.network = Network((3 * n, *self.hidden, n), seed=self.seed)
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
        first = not self.trained
        options: dict[str, Any] = {
            "method": self.method,
            "epochs": self.teacher_epochs if first else self.epochs,
            "seed": self.seed + self.trainings,
        }
        if self.method == "modified" and not first:
            options["alpha"] = self.alpha
        self.last_report = train(self.network, X, Y, **options)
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
        if self.smooth:
            x = low_pass(x, self.smooth, trial.desired.dt)
        return x[:: self.stride(steps)]

    def stride(self, steps: int) -> int:
        """Every how many samples of a trial of ``steps`` the training data keep one."""
        return max(1, math.ceil(steps / self.samples))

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


def low_pass(x: np.ndarray, cutoff: float, dt: float) -> np.ndarray:
    """Zero-phase 2nd-order Butterworth low-pass of each column of x (run both ways).

    Args:
        x: (samples, channels) signals sampled every dt.
        cutoff: -3 dB frequency of one pass, Hz (below the Nyquist frequency 1 / (2 dt)).
        dt: sample time, s.
    """
    b, a = butter(2, cutoff * 2.0 * dt)
    # The signal is extended by its odd reflection at both ends over one period of the
    # cutoff (scipy's default, 6 samples, leaves edge transients of a few % of the signal).
    padlen = min(math.ceil(1.0 / (cutoff * dt)), x.shape[0] - 1)
    return filtfilt(b, a, x, axis=0, padlen=padlen)


def _widths(hidden: Sequence[int] | int) -> tuple[int, ...]:
    items = [hidden] if isinstance(hidden, (int, float)) else list(hidden)
    try:
        widths = tuple(int(h) for h in items)
        whole = all(float(h) == int(h) for h in items)
    except (TypeError, ValueError):
        whole = False
    if not whole or not widths or min(widths) < 1:
        raise ReplearnError(
            f"hidden = {hidden!r} must be one or more positive whole layer widths, "
            "e.g. hidden=(25, 35) (--gain hidden=25,35)"
        )
    return widths


def _count(name: str, value: Any, minimum: int = 1) -> int:
    # The command line gives numbers as floats: 20.0 is accepted as 20.
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or value != int(value) or value < minimum:
        raise ReplearnError(f"{name} = {value!r} must be a whole number >= {minimum}")
    return int(value)
