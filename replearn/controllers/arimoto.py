"""Arimoto's first-generation learning laws, D-, P- and PD-type (2.1)-(2.4), on any robot.

The thesis states (2.3) for x' = f(t, x) + B u, y = C x with u_{k+1} = u_k + Gamma e_k',
e_k = y_d - y_k, and asks for ||I - C B Gamma|| < 1. A robot, with x = (q, q'), has
B = [0; M(q)^-1]. The output must have relative degree one for C B to be invertible, so, as
in Arimoto's robot papers, **the output is the joint velocity**, y = q' (C = [0 I],
C B = M^-1). Then

- D-type: u_{k+1}(i) = u_k(i) + Gamma(i) (e_k(i+1) - e_k(i)) / dt, the acceleration error;
- P-type: u_{k+1}(i) = u_k(i) + Phi(i) e_k(i+1), the velocity error;
- PD-type: both terms.

Sampling (our reading): the command u(i) is held over [t_i, t_{i+1}), so the first sample it
moves is i + 1. The acceleration error is the forward difference of the measured velocity
error over that interval, the acceleration that u(i) actually produced, and the P term uses
e(i + 1). For the sampled plant the first Markov parameter is dv(i+1)/du(i) = dt M^-1 (to
first order in dt), so the condition (2.3)-1 reads, evaluated on the nominal model M~ along
q_d (2-norm, largest over the samples):

    D:  ||I - M~^-1 Gamma||,   P: ||I - dt M~^-1 Phi||,   PD: ||I - M~^-1 (Gamma + dt Phi)||

It is checked in :meth:`Arimoto.reset` and a :class:`ReplearnWarning` is issued before the
first trial when it is not below 1.

Current-trial feedback. As printed the law is open loop. Open loop, with u_0 the nominal
inverse dynamics, a robot under a 0.2 model error drifts far from q_d in the first trial
(RMS error 5.5 rad on the ch. 8 two-link arm, 4.2 rad on the Panda, 0.24 rad on the UR5:
gravity acting on wrong masses, unopposed), where M(q) is nothing like M~(q_d) and the
condition checked along q_d says nothing; the trials then diverge (trial 10: 6.0, 7.9 and
1.4 rad). So every form runs by default with a PD on the current trial's error
(``feedback=True``, PD of bandwidth 10 rad/s scaled by the inertia), the "previous plus
current cycle" arrangement of the ILC literature; ``feedback=False`` gives the law as
printed. u_k in the update is the command the robot got in trial k (feedforward plus
feedback, after saturation): the correction estimates the whole torque that was missing, so
the next feedforward takes over what the feedback gave; with Gamma = M the D-type is then
exact on a pure inertia (u_{k+1} = M q_d'' + h(q_k, q_k')).

The P-type's condition holds for any reasonable Phi, and it still grows the error when Phi
is large: a velocity error integrates every past torque error, so the correction at sample
i also re-corrects what the earlier samples caused. With the PD (kd = 2 w M) the trials
contract at every frequency only for Phi below about 1.4 w M, hence phi = 5 /s by default.
"""

from __future__ import annotations

import warnings
from abc import abstractmethod
from collections.abc import Sequence
from typing import Any

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.controllers.pd import pd_gains
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.gains import per_joint
from replearn.plants.base import Measurement
from replearn.trial import Trial

Gain = float | Sequence[float]


def nominal_inertia_along(task: Task) -> np.ndarray:
    """M~(q_d(t_i)) of the nominal model at the N command samples, (N, dof, dof)."""
    tr, model = task.trajectory, task.model
    return np.stack([model.mass_matrix(q) for q in tr.q[:-1]])


def model_torque_along(task: Task) -> np.ndarray:
    """The nominal model's inverse dynamics along q_d at the N command samples, (N, dof)."""
    tr, model = task.trajectory, task.model
    return np.stack([model.inverse_dynamics(tr.q[i], tr.v[i], tr.a[i]) for i in range(tr.steps)])


def switch(value: Any, name: str) -> bool:
    """An on/off option from Python (bool) or the command line (1/0, on/off, true/false)."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int | float) and value in (0, 1):
        return bool(value)
    if isinstance(value, str) and value.lower() in ("on", "off", "true", "false", "yes", "no"):
        return value.lower() in ("on", "true", "yes")
    raise ReplearnError(f"option {name} is on or off (true/false, 1/0); got {value!r}.")


def max_norm(matrices: np.ndarray) -> float:
    """max over the first axis of the 2-norm (largest singular value) of each matrix."""
    return float(np.max(np.linalg.norm(matrices, ord=2, axis=(1, 2))))


def warn_if_fails(value: float, condition: str, law: str, hint: str) -> None:
    """Warn (ReplearnWarning) when a convergence figure ``value`` is not below 1."""
    if not value < 1.0:
        warnings.warn(
            f"{law}: convergence condition {condition} < 1 fails on the nominal model along "
            f"the desired motion (it is {value:.3g}); the trials may not converge. {hint}",
            ReplearnWarning,
            stacklevel=3,
        )


class FeedforwardILC(Controller):
    """An open-loop learned command u_k(i) per sample, updated between trials.

    The common frame of the first-generation laws (2.3), (2.24) and (2.30): the command of
    trial k is the learned u_k (feedforward part), plus, as an option that is not in the
    thesis's laws, a PD on the current trial's error (feedback part). The update starts
    from the command the robot got in trial k (see the module docstring).

    Args:
        start: u_0: 'model' (the nominal model's inverse dynamics along q_d, our default)
            or 'zero'.
        feedback: add the current-trial PD feedback -kp e - kd e' (on by default).
        kp, kd: its gains per joint (N m/rad, N m s/rad); default from the model inertia.
        bandwidth: of the default PD gains, rad/s.
    """

    def __init__(
        self,
        start: str = "model",
        feedback: bool = True,
        kp: Gain | None = None,
        kd: Gain | None = None,
        bandwidth: float = 10.0,
    ) -> None:
        if start not in ("zero", "model"):
            raise ReplearnError(f"start must be 'zero' or 'model'; got '{start}'.")
        if not bandwidth > 0:
            raise ReplearnError(f"bandwidth must be > 0 rad/s; got {bandwidth}.")
        self.start = start
        self.feedback = switch(feedback, "feedback")
        self._kp, self._kd, self.bandwidth = kp, kd, bandwidth

    def reset(self, task: Task) -> None:
        """Resolve the PD gains and set u_0."""
        super().reset(task)
        tr, n = task.trajectory, task.model.dof
        if self.feedback:
            self.kp, self.kd = pd_gains(task, self._kp, self._kd, self.bandwidth)
        else:
            self.kp = self.kd = np.zeros(n)
        self.u = model_torque_along(task) if self.start == "model" else np.zeros((tr.steps, n))
        self._q, self._v = tr.q, tr.v

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """The optional PD (feedback) and the learned u_k(i) (feedforward)."""
        if self.feedback:
            fb = -self.kp * (y.q - self._q[i]) - self.kd * (y.v - self._v[i])
        else:
            fb = np.zeros(self.task.model.dof)
        return fb, self.u[i]

    def learn(self, trial: Trial) -> None:
        """u_{k+1} = u_k + the law's correction, u_k the command the robot got in trial k.

        u_k is the applied command (feedforward plus feedback, after saturation), not the
        feedforward alone: the correction estimates the whole torque that was missing, so
        with current-trial feedback the next feedforward must take over what the feedback
        gave (else the D-type, which would be exact, drifts by the feedback each trial);
        and a saturated command is not learned past what the robot could get.
        """
        self.u = trial.u + self.correction(trial)

    @abstractmethod
    def correction(self, trial: Trial) -> np.ndarray:
        """The change of the learned command from the finished trial, (N, dof)."""


def velocity_error(trial: Trial) -> np.ndarray:
    """e = q_d' - q' (the thesis's sign, y_d - y) of the measured velocity, (N + 1, dof)."""
    return trial.desired.v - trial.v_measured


class Arimoto(FeedforwardILC):
    """Arimoto's law (2.3) with the velocity as output: D-, P- or PD-type by ``kind``.

    Learning operators (our choice; the thesis gives Gamma only as a matrix meeting the
    condition): with ``operator='model'`` Gamma(i) = M~(q_d(t_i)) diag(gamma) and
    Phi(i) = M~(q_d(t_i)) diag(phi), the nominal inertia along the desired motion, so that
    the condition is |1 - gamma| for the D-type on the nominal model and any robot gets the
    same rate without tuning; with ``operator='diagonal'`` they are constant diagonal
    matrices, Gamma = diag(gamma_j * mean_t M~_jj) (Arimoto's constant gain, scaled by the
    inertia each joint sees), for which the coupling of M makes the condition a real test.

    Args:
        kind: 'd', 'p' or 'pd'.
        gamma: D gain relative to the inertia, dimensionless, per joint; > 0.
        phi: P gain relative to the inertia, 1/s, per joint; > 0.
        operator: 'model' or 'diagonal', see above.
        start, feedback, kp, kd, bandwidth: see :class:`FeedforwardILC`.
    """

    def __init__(
        self,
        kind: str = "d",
        gamma: Gain = 1.0,
        phi: Gain = 5.0,
        operator: str = "model",
        start: str = "model",
        feedback: bool = True,
        kp: Gain | None = None,
        kd: Gain | None = None,
        bandwidth: float = 10.0,
    ) -> None:
        super().__init__(start, feedback, kp, kd, bandwidth)
        if kind not in ("d", "p", "pd"):
            raise ReplearnError(f"kind must be 'd', 'p' or 'pd'; got '{kind}'.")
        if operator not in ("model", "diagonal"):
            raise ReplearnError(f"operator must be 'model' or 'diagonal'; got '{operator}'.")
        self.kind, self.operator = kind, operator
        self._gamma, self._phi = gamma, phi

    def reset(self, task: Task) -> None:
        """Resolve the learning operators and check (2.3)-1 on the nominal model."""
        super().reset(task)
        n, dt = task.model.dof, task.dt
        M = nominal_inertia_along(task)
        zero = np.zeros_like(M)
        use_d, use_p = "d" in self.kind, "p" in self.kind
        self.gamma = per_joint(self._gamma, n, "gamma") if use_d else np.zeros(n)
        self.phi = per_joint(self._phi, n, "phi") if use_p else np.zeros(n)
        self.Gamma = self._operator(M, self.gamma) if use_d else zero
        self.Phi = self._operator(M, self.phi) if use_p else zero
        # I - C B (Gamma + dt Phi) with C B = M~^-1 per unit of the D term (module docstring).
        eye = np.eye(n)
        self.condition = max_norm(eye - np.linalg.solve(M, self.Gamma + dt * self.Phi))
        warn_if_fails(
            self.condition,
            "max_t ||I - C B Gamma||",
            f"{self.name} (2.3)",
            "Use 0 < gamma < 2 and dt * phi << 1 with operator=model (a constant diagonal "
            "operator ignores the coupling of M).",
        )

    def _operator(self, M: np.ndarray, rel: np.ndarray) -> np.ndarray:
        if self.operator == "model":
            return M * rel[None, None, :]  # M~ diag(rel)
        scale = rel * np.mean(np.diagonal(M, axis1=1, axis2=2), axis=0)
        return np.broadcast_to(np.diag(scale), M.shape).copy()

    def correction(self, trial: Trial) -> np.ndarray:
        """Gamma (e(i+1) - e(i)) / dt + Phi e(i+1), e the velocity error."""
        e = velocity_error(trial)
        dt = trial.desired.dt
        delta = np.zeros((trial.desired.steps, e.shape[1]))
        if "d" in self.kind:
            delta += np.einsum("ijk,ik->ij", self.Gamma, (e[1:] - e[:-1]) / dt)
        if "p" in self.kind:
            delta += np.einsum("ijk,ik->ij", self.Phi, e[1:])
        return delta


class ArimotoD(Arimoto):
    """D-type (2.3): u_{k+1} = u_k + Gamma e_k', e = q_d' - q', plus current-trial PD.

    Args:
        gamma: D gain relative to the nominal inertia (dimensionless); 1 corrects, on the
            nominal model, the whole acceleration error of each sample in one trial.
        operator, start, feedback, kp, kd, bandwidth: see :class:`Arimoto`.
    """

    name = "arimoto-d"
    summary = "Arimoto D-type ILC u_{k+1} = u_k + Gamma e_k' on the velocity output (2.1)-(2.4)"

    def __init__(
        self,
        gamma: Gain = 1.0,
        operator: str = "model",
        start: str = "model",
        feedback: bool = True,
        kp: Gain | None = None,
        kd: Gain | None = None,
        bandwidth: float = 10.0,
    ) -> None:
        super().__init__("d", gamma, 5.0, operator, start, feedback, kp, kd, bandwidth)


class ArimotoP(Arimoto):
    """P-type (2.3): u_{k+1} = u_k + Phi e_k, e = q_d' - q'; with current-trial PD by default.

    Args:
        phi: P gain relative to the nominal inertia, 1/s.
        operator, start, feedback, kp, kd, bandwidth: see :class:`Arimoto`.
    """

    name = "arimoto-p"
    summary = "Arimoto P-type ILC u_{k+1} = u_k + Phi e_k on the velocity output (2.3)"

    def __init__(
        self,
        phi: Gain = 5.0,
        operator: str = "model",
        start: str = "model",
        feedback: bool = True,
        kp: Gain | None = None,
        kd: Gain | None = None,
        bandwidth: float = 10.0,
    ) -> None:
        super().__init__("p", 1.0, phi, operator, start, feedback, kp, kd, bandwidth)


class ArimotoPD(Arimoto):
    """PD-type (2.3): u_{k+1} = u_k + Gamma e_k' + Phi e_k on the velocity output.

    Args:
        gamma, phi: D and P gains relative to the nominal inertia (dimensionless, 1/s).
        operator, start, feedback, kp, kd, bandwidth: see :class:`Arimoto`.
    """

    name = "arimoto-pd"
    summary = "Arimoto PD-type ILC u_{k+1} = u_k + Gamma e_k' + Phi e_k, velocity output (2.3)"

    def __init__(
        self,
        gamma: Gain = 1.0,
        phi: Gain = 5.0,
        operator: str = "model",
        start: str = "model",
        feedback: bool = True,
        kp: Gain | None = None,
        kd: Gain | None = None,
        bandwidth: float = 10.0,
    ) -> None:
        super().__init__("pd", gamma, phi, operator, start, feedback, kp, kd, bandwidth)
