"""Will these gains converge on this robot? A check before any trial, from the trial model.

A law whose update is linear in the last trial, u_{k+1} = u_k + L(trial k), drives the
distance of its feedforward to the one that tracks exactly, du_k = u_k - u*, as

    du_{k+1} = T du_k,   T = I - L G   (to first order),

with G the trial model (:mod:`replearn.trial_model`) of the law's NOMINAL robot along the
desired motion, closed with the law's own current-trial feedback. Then (the classical ILC
conditions, Bristow, Tharayil and Alleyne 2006):

- ||T|| < 1: du_k shrinks in norm every trial (monotone convergence). The norm is that of
  the torque in units of the PD's stiffness, ||kp^-1 du|| (radians of error the PD would
  hold against it; the metric of norm-optimal's S): the norm of D^-1 T D, D = diag(kp),
  found by power iteration on its T^T T (a lower bound that converges from below);
- rho(T) < 1: du_k -> 0 as k -> infinity (asymptotic convergence), perhaps after a
  transient growth; rho (the same in any metric) as the largest Ritz value of a 40-step
  Arnoldi on T (a lower bound: T is within 1e-6 of I on most of its space, a cluster that
  ARPACK's restarted Arnoldi cannot resolve in reasonable time, while an eigenvalue that
  stands out, above 1 or well below, is found in a few tens of steps);
- rho(T) > 1: the trials diverge.

T per law (e is the link position error at samples 1..N, F = dfb/dff the change of the
law's PD feedback that a feedforward change causes, also from the trial model):

- pd-feedforward (2.20), H_{k+1} = H_k + beta fb_k:  T = I + beta F;
- arimoto-d/-p/-pd (2.3) with u_k the applied command ff + fb:
  T = I + F - (Gamma D + Phi) dv/du, D the forward difference of the velocity;
- norm-optimal:  T = I - (G^T Q G + S + R)^-1 (G^T Q G + R);
- gradient:  T = I - beta W^-1 G^T Q G;

then (1 - gamma) I + Qf(T - I) with a Q-filter Qf and forgetting gamma. On the nominal model
only: a model error changes G, which is why the bound is a prediction, not a guarantee.
Laws whose update is not a linear map of the trial (neural networks, adaptive laws that
learn within a trial, PD alone) get a result that says why they are not checkable.

A high-frequency direction that the sampled loop barely passes (the first Markov
parameter of a held torque on a position is dt^2 / 2 M^-1) is barely learned either: T is
within 1e-6 of 1 there for every law, so "converges" can mean "converges very slowly at the
highest frequencies"; :attr:`CheckResult.report` says so when rho or the norm are within
1e-3 of 1.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from replearn.controllers.base import Controller, PlantSpec, Task
from replearn.plants.base import Plant
from replearn.robot import Robot
from replearn.trajectory import Trajectory
from replearn.trial_model import (
    TrialModel,
    desired_reference,
    feedback_matrix,
    linearise,
    model_plant,
    power_norm,
)

Operator = Callable[[np.ndarray], np.ndarray]

#: within this of 1, a contraction is reported as slow.
SLOW = 1e-3

#: why a law has no linear learning map, by name (others get a generic reason).
REASONS = {
    "pd": "it learns nothing: the same PD every trial, the error does not change",
    "computed-torque": "it learns nothing between trials",
    "neural": "its update trains a neural network, not a linear map of the error",
    "neural-flexible": "its update trains a neural network, not a linear map of the error",
    "neural-force": "its update trains a neural network, not a linear map of the error",
}

VERDICTS = ("converges monotonically", "converges", "diverges", "not checkable")


@dataclass(frozen=True)
class CheckResult:
    """What :func:`check` found.

    Attributes:
        law: the controller's name.
        verdict: one of :data:`VERDICTS`.
        norm: ||I - L G||_2, the per-trial contraction bound of the feedforward's distance to
            the exact one (None when not checkable).
        radius: rho(I - L G), which decides asymptotic convergence (None when not checkable).
        reason: why not checkable, or how the figures were found.
        seconds: what the check cost, s.
        details: anything else (iterations, method of rho, the model's ||G||).
    """

    law: str
    verdict: str
    norm: float | None = None
    radius: float | None = None
    reason: str = ""
    seconds: float = 0.0
    details: dict[str, Any] | None = None

    @property
    def checkable(self) -> bool:
        """Whether the law has a linear learning map that was checked."""
        return self.verdict != "not checkable"

    @property
    def converges(self) -> bool:
        """Predicted to converge (monotonically or not)."""
        return self.verdict in VERDICTS[:2]

    def report(self) -> str:
        """One line."""
        if not self.checkable:
            return f"{self.law}: not checkable because {self.reason}."
        slow = ""
        if self.verdict != "diverges" and min(abs(1 - self.norm), abs(1 - self.radius)) < SLOW:
            slow = " (slowly at the frequencies the loop barely passes)"
        return (
            f"{self.law}: {self.verdict}{slow}: per-trial contraction ||I - LG|| = "
            f"{self.norm:.6g}, spectral radius {self.radius:.6g} (nominal model, "
            f"{self.seconds:.2f} s)."
        )


def check(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    model: Robot,
    *,
    knowledge: PlantSpec = None,
    iterations: int = 60,
) -> CheckResult:
    """Predict, before any trial, whether ``controller``'s gains converge (module docstring).

    Args:
        plant: the plant to be driven (only its type and its spec are used: the law knows
            only the model).
        controller: the law with its gains; it is reset here (as :func:`replearn.learn`
            does before the first trial).
        trajectory: the desired motion.
        model: the nominal robot the law is given.
        knowledge: what the law is told of the plant (``Task.plant``; None for
            ``plant.spec``, as :func:`replearn.learn` does).
        iterations: most power iterations for the norm.
    """
    start = time.perf_counter()
    task = Task(trajectory, model, plant.spec if knowledge is None else knowledge)
    name = getattr(controller, "name", type(controller).__name__)
    try:
        pair = learning_operator(controller, task)
    except NotCheckable as why:
        return CheckResult(name, "not checkable", reason=str(why))
    T0, Tt0 = pair
    shape = (trajectory.steps, model.dof)
    D = getattr(controller, "kp", None)
    D = np.ones(model.dof) if D is None else np.asarray(D, float)

    def T(x):
        return T0(x * D) / D

    def Tt(x):
        return Tt0(x / D) * D

    norm = power_norm(T, Tt, shape, iterations)
    radius, method = spectral_radius(T, shape)
    if norm < 1.0:
        verdict = VERDICTS[0]
    elif radius < 1.0:
        verdict = VERDICTS[1]
    else:
        verdict = VERDICTS[2]
    return CheckResult(
        name,
        verdict,
        norm,
        radius,
        reason=f"norm by power iteration, radius by {method}",
        seconds=time.perf_counter() - start,
        details={"radius_method": method},
    )


class NotCheckable(Exception):
    """Raised by :func:`learning_operator` with the reason."""


def spectral_radius(
    T: Operator, shape: tuple[int, int], steps: int = 40, seed: int = 0
) -> tuple[float, str]:
    """Rho(T) as the largest |Ritz value| of a ``steps``-step Arnoldi (module docstring)."""
    size = shape[0] * shape[1]
    m = min(steps, size)
    V = np.zeros((m + 1, size))
    H = np.zeros((m + 1, m))
    v = np.random.default_rng(seed).standard_normal(size)
    V[0] = v / np.linalg.norm(v)
    k = m
    for j in range(m):
        w = T(V[j].reshape(shape)).ravel()
        for _ in range(2):  # twice: full reorthogonalisation
            h = V[: j + 1] @ w
            w -= h @ V[: j + 1]
            H[: j + 1, j] += h
        H[j + 1, j] = np.linalg.norm(w)
        if H[j + 1, j] < 1e-14:
            k = j + 1
            break
        V[j + 1] = w / H[j + 1, j]
    ritz = np.linalg.eigvals(H[:k, :k])
    return float(np.max(np.abs(ritz))), f"{k}-step Arnoldi"


def learning_operator(controller: Controller, task: Task) -> tuple[Operator, Operator]:
    """(T, T^T) of the law's learning map on the feedforward, after resetting it on ``task``.

    Raises:
        NotCheckable: the law's update is not a linear map of the trial.
    """
    name = getattr(controller, "name", "")
    if name in REASONS:
        raise NotCheckable(REASONS[name])
    from replearn.controllers.arimoto import Arimoto
    from replearn.controllers.norm_optimal import ModelILC
    from replearn.controllers.pd_feedforward import PDFeedforward

    if isinstance(controller, ModelILC):
        controller.reset(task)
        return controller.learning_operator(controller.model_1)
    if isinstance(controller, PDFeedforward):
        controller.reset(task)
        G = _rigid_model(task, controller.kp, controller.kd)
        beta = controller.options.beta

        def T(x):
            return x + beta * G.feedback_change(x)

        def Tt(x):
            return x + beta * G.feedback_adjoint(x)

        return T, Tt
    if isinstance(controller, Arimoto):
        controller.reset(task)
        G = _rigid_model(task, controller.kp, controller.kd)
        return _arimoto_operator(G, controller.Gamma, controller.Phi, task.dt)
    raise NotCheckable(
        REASONS.get(
            name,
            f"its update is not a linear map of the last trial that replearn knows "
            f"('{name}': adaptive within the trial, or nonlinear in the error)",
        )
    )


def _rigid_model(task: Task, kp: np.ndarray, kd: np.ndarray) -> TrialModel:
    """G of the rigid nominal model along q_d with the PD (kp, kd)."""
    plant = model_plant(task.model)
    X, U = desired_reference(plant, task.trajectory)
    K = feedback_matrix(np.asarray(kp, float), np.asarray(kd, float), X.shape[1])
    return linearise(plant, X, U, K, task.dt)


def _arimoto_operator(
    G: TrialModel, Gamma: np.ndarray, Phi: np.ndarray, dt: float
) -> tuple[Operator, Operator]:
    """T = I + F - (Gamma D + Phi) dv/du for (2.3) with the velocity output."""
    n, half = G.dof, G.states // 2

    def corr(x):
        dv = G.velocity_change(x)
        return -(
            np.einsum("ijk,ik->ij", Gamma, (dv[1:] - dv[:-1]) / dt)
            + np.einsum("ijk,ik->ij", Phi, dv[1:])
        )

    def corr_t(w):
        gw = np.einsum("ikj,ik->ij", Gamma, w) / dt
        pw = np.einsum("ikj,ik->ij", Phi, w)
        wx = np.zeros((G.steps + 1, G.states))
        wx[1:, half : half + n] -= gw + pw
        wx[:-1, half : half + n] += gw
        return G.state_adjoint(wx)

    def T(x):
        return x + G.feedback_change(x) + corr(x)

    def Tt(x):
        return x + G.feedback_adjoint(x) + corr_t(x)

    return T, Tt


__all__ = ["CheckResult", "check", "learning_operator", "spectral_radius"]
