"""The frame of the first-generation learning laws: a learned command per sample, plus a PD.

Shared by Arimoto's laws (2.3), the discrete-time law (2.24) and Newton's (2.30); see
:mod:`replearn.controllers.arimoto` for why the current-trial PD is on by default.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass

import numpy as np

from replearn.controllers.base import Controller, TableCommand, Task, along_key, shared
from replearn.controllers.pd import PDOptions, pd_gains
from replearn.controllers.qfilter import FilterOptions, apply_filter, forget, make_qfilter
from replearn.core.trial import Trial
from replearn.options import switch, word
from replearn.plants.base import Measurement


@dataclass(frozen=True)
class FeedforwardILCOptions(PDOptions, FilterOptions):
    """u_0, the optional current-trial PD, the Q-filter and forgetting of these laws."""

    owner = "controller (feedforward ILC)"

    start: str = word(
        "model",
        ("model", "zero"),
        help="u_0: the nominal model's inverse dynamics along q_d, or zero",
    )
    feedback: bool = switch(
        True, help="add the current-trial PD -kp e - kd e' (not in the thesis's laws)"
    )


def nominal_inertia_along(task: Task) -> np.ndarray:
    """M~(q_d(t_i)) of the nominal model at the N command samples, (N, dof, dof).

    Computed once per nominal model and motion in a process (:func:`shared`).
    """
    tr, model = task.trajectory, task.model
    return shared(
        ("inertia along", along_key(model, tr.q[:-1])),
        lambda: np.stack([model.mass_matrix(q) for q in tr.q[:-1]]),
    )


def model_torque_along(task: Task) -> np.ndarray:
    """The nominal model's inverse dynamics along q_d at the N command samples, (N, dof).

    Computed once per nominal model and motion in a process (:func:`shared`).
    """
    tr, model = task.trajectory, task.model
    N = tr.steps
    return shared(
        ("torque along", along_key(model, tr.q[:N], tr.v[:N], tr.a[:N])),
        lambda: np.stack([model.inverse_dynamics(tr.q[i], tr.v[i], tr.a[i]) for i in range(N)]),
    )


def velocity_error(trial: Trial) -> np.ndarray:
    """e = q_d' - q' (the thesis's sign, y_d - y) of the measured velocity, (N + 1, dof)."""
    return trial.desired.v - trial.v_measured


class FeedforwardILC(Controller):
    """An open-loop learned command u_k(i) per sample, updated between trials.

    The common frame of the first-generation laws (2.3), (2.24) and (2.30): the command of
    trial k is the learned u_k (feedforward part), plus, as an option that is not in the
    thesis's laws, a PD on the current trial's error (feedback part). The update starts
    from the command the robot got in trial k (see :mod:`replearn.controllers.arimoto`).
    Options: :class:`FeedforwardILCOptions`.
    """

    Options = FeedforwardILCOptions
    memory_fields = ("u",)
    options: FeedforwardILCOptions

    def reset(self, task: Task) -> None:
        """Resolve the PD gains and set u_0."""
        super().reset(task)
        o = self.options
        tr, n = task.trajectory, task.model.dof
        if o.feedback:
            self.kp, self.kd = pd_gains(task, o.kp, o.kd, o.bandwidth)
        else:
            self.kp = self.kd = np.zeros(n)
        self.u = model_torque_along(task) if o.start == "model" else np.zeros((tr.steps, n))
        self._q, self._v = tr.q, tr.v
        self.u_first = self.u.copy()
        self.qfilter = make_qfilter(o.qfilter, tr.dt, o.bandwidth)
        self.rate = 1.0  # the share of the law's correction applied (back_off lowers it)

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """The optional PD (feedback) and the learned u_k(i) (feedforward)."""
        if self.options.feedback:
            fb = -self.kp * (y.q - self._q[i]) - self.kd * (y.v - self._v[i])
        else:
            fb = np.zeros(self.task.model.dof)
        return fb, self.u[i]

    def table_command(self) -> TableCommand:
        """The optional PD and the learned table u_k."""
        return TableCommand(self.kp, self.kd, self._q, self._v, self.u, self.options.feedback)

    def learn(self, trial: Trial) -> None:
        """u_{k+1} = u_k + the law's correction, u_k the command the robot got in trial k.

        u_k is the applied command (feedforward plus feedback, after saturation), not the
        feedforward alone: the correction estimates the whole torque that was missing, so
        with current-trial feedback the next feedforward must take over what the feedback
        gave (else the D-type, which would be exact, drifts by the feedback each trial);
        and a saturated command is not learned past what the robot could get.

        With a Q-filter Q and forgetting gamma (off by default) the increment over the
        learned command is filtered: u_{k+1} = u_k + Q(trial.u - u_k + correction) -
        gamma (u_k - u_0); with both off that is the update above.
        """
        correction = self.rate * self.correction(trial)
        if self.qfilter is None and not self.options.forgetting:
            self.u = trial.u + correction
            return
        step = apply_filter(self.qfilter, trial.u - self.u + correction)
        self.u = self.u + step + forget(self.u, self.u_first, self.options.forgetting)

    def back_off(self, factor: float) -> bool:
        """The law's correction times ``factor``: its learning operator scaled.

        Arimoto's Gamma and Phi (2.3), the discrete-time law's L (2.24), Newton's gain (2.30):
        each correction is linear in it. The command the robot got is still taken over whole.
        """
        self.rate *= factor
        return True

    @abstractmethod
    def correction(self, trial: Trial) -> np.ndarray:
        """The change of the learned command from the finished trial, (N, dof)."""
