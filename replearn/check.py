"""Will these gains converge on this robot? A check before any trial, from the trial model.

Readings, our choices and what was measured: ``docs/readings.md``
(replearn.check).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from replearn.controllers.base import Controller, PlantSpec, Task
from replearn.frozen import (
    FREQUENCIES,
    POSTURES,
    ROUNDING,
    Frozen,
    _forgetting,
    _frozen_rigid,
    _qfilter,
    _samples,
)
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
    step_jacobian,
)

Operator = Callable[[np.ndarray], np.ndarray]

#: within this of 1, a contraction is reported as slow.
SLOW = 1e-3


#: samples along the motion at which the fast check takes the lifted diagonal blocks.
DIAGONALS = 41

#: why a law has no linear learning map, by name (others get a generic reason).
REASONS = {
    "pd": "it learns nothing: the same PD every trial, the error does not change",
    "computed-torque": "it learns nothing between trials",
    "neural": "its update trains a neural network, not a linear map of the error",
    "neural-flexible": "its update trains a neural network, not a linear map of the error",
    "neural-force": "its update trains a neural network, not a linear map of the error",
}

VERDICTS = ("converges monotonically", "converges", "diverges", "not checkable", "may diverge")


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
        note = ""
        d = self.details or {}
        if self.verdict == "may diverge" and self.radius > 1 + ROUNDING:
            note = (
                " (with the Q-filter the radius is the frozen-time estimate, not the lifted "
                "map's; check(..., exact=True), `replearn check --exact`, computes that)"
            )
        elif self.verdict == "may diverge":
            note = (
                " (every eigenvalue of I - LG is 1: the update does not see the sampled "
                "loop's one-step delay, and the frequency below grows, if at all, slowly and "
                "after the first trials)"
            )
        elif self.verdict != "diverges" and min(abs(1 - self.norm), abs(1 - self.radius)) < SLOW:
            note = " (slowly at the frequencies the loop barely passes)"
        at = (
            f" at {d['norm_at_hz']:.3g} Hz"
            if "norm_at_hz" in d and self.norm > 1 + ROUNDING
            else ""
        )
        return (
            f"{self.law}: {self.verdict}{note}: per-trial contraction ||I - LG|| = "
            f"{_figure(self.norm)}{at}, spectral radius {_figure(self.radius)} (nominal "
            f"model, {self.seconds:.2f} s)."
        )


def check(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    model: Robot,
    *,
    knowledge: PlantSpec = None,
    exact: bool = False,
    iterations: int = 60,
    postures: int = POSTURES,
    frequencies: int = FREQUENCIES,
) -> CheckResult:
    """Predict, before any trial, whether ``controller``'s gains converge (docs/readings.md).

    Args:
        plant: the plant to be driven (only its type and its spec are used: the law knows
            only the model).
        controller: the law with its gains; it is reset here (as :func:`replearn.learn`
            does before the first trial).
        trajectory: the desired motion.
        model: the nominal robot the law is given.
        knowledge: what the law is told of the plant (``Task.plant``; None for
            ``plant.spec``, as :func:`replearn.learn` does).
        exact: the lifted figures (power iteration on the whole trial model, the diagonal
            blocks at every sample, Arnoldi with a Q-filter) instead of the fast ones.
        iterations: most power iterations for the norm (``exact``).
        postures: how many frozen postures along the motion (fast).
        frequencies: points of the frequency grid, 0 to Nyquist (fast).
    """
    start = time.perf_counter()
    task = Task(trajectory, model, plant.spec if knowledge is None else knowledge)
    name = getattr(controller, "name", type(controller).__name__)
    N = trajectory.steps
    try:
        if exact:
            T0, Tt0 = learning_operator(controller, task)
            frozen = frozen_operator(controller, task, np.arange(N), fresh=False)
        else:
            frozen = frozen_operator(
                controller, task, np.union1d(_samples(N, postures), _samples(N, DIAGONALS))
            )
    except NotCheckable as why:
        return CheckResult(name, "not checkable", reason=str(why))
    details: dict[str, Any] = {}
    if exact:
        shape = (N, model.dof)
        D = frozen.metric

        def T(x):
            return T0(x * D) / D

        def Tt(x):
            return Tt0(x / D) * D

        norm = power_norm(T, Tt, shape, iterations)
        how = "norm by power iteration on the lifted map"
        radius, method = frozen.lifted_radius(np.arange(N), norm)
        if radius is None:
            radius, method = spectral_radius(T, shape)
    else:
        structured = frozen.qfilter is None
        norm, freq_radius, where = frozen.frequency_norm(
            _samples(N, postures), frequencies, radius=not structured
        )
        details.update(where)
        how = f"norm from the frozen-time frequency response at {postures} postures"
        radius, method = frozen.lifted_radius(_samples(N, DIAGONALS), norm)
        if radius is None:
            radius, method = freq_radius, "the frozen-time frequency response"
    details["radius_method"] = method
    if norm <= 1.0 + ROUNDING:
        verdict = VERDICTS[0]
    elif radius < 1.0:
        verdict = VERDICTS[1]
    elif radius <= 1.0 + ROUNDING:
        verdict = VERDICTS[4]  # marginal: every eigenvalue 1, and some frequency grows
    else:
        verdict = VERDICTS[2]
    if verdict == VERDICTS[2] and method == "the frozen-time frequency response":
        # a Q-filter makes T non-causal: the frozen-time rho is an estimate, not the lifted
        # map's (on the Panda with the noise's Q-filter it says 1.12 while the run falls)
        verdict = VERDICTS[4]
    return CheckResult(
        name,
        verdict,
        norm,
        radius,
        reason=f"{how}, radius by {method}",
        seconds=time.perf_counter() - start,
        details=details,
    )


def _figure(x: float) -> str:
    """A figure near 1 as 1 - d, where six digits would round it to 1."""
    if abs(1.0 - x) <= ROUNDING:
        return "1"
    if abs(1.0 - x) < 1e-5:
        return f"1 {'-' if x < 1 else '+'} {abs(1.0 - x):.2g}"
    return f"{x:.6g}"


class NotCheckable(Exception):
    """Raised by :func:`learning_operator` with the reason."""


def spectral_radius(
    T: Operator, shape: tuple[int, int], steps: int = 40, seed: int = 0
) -> tuple[float, str]:
    """Rho(T) as the largest |Ritz value| of a ``steps``-step Arnoldi (docs/readings.md)."""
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
        beta = controller.beta

        return _wrapped(
            lambda x: beta * G.feedback_change(x),
            lambda x: beta * G.feedback_adjoint(x),
            _forgetting(controller),
            _qfilter(controller),
        )
    if isinstance(controller, Arimoto):
        controller.reset(task)
        G = _rigid_model(task, controller.kp, controller.kd)
        inner, inner_t = _arimoto_operator(G, controller.Gamma, controller.Phi, task.dt)
        return _wrapped(inner, inner_t, _forgetting(controller), _qfilter(controller))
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
    """T - I = F - (Gamma D + Phi) dv/du for (2.3) with the velocity output, and its adjoint."""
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

    def inner(x):
        return G.feedback_change(x) + corr(x)

    def inner_t(x):
        return G.feedback_adjoint(x) + corr_t(x)

    return inner, inner_t


def _wrapped(
    inner: Operator, inner_t: Operator, gamma: float, qf: Any
) -> tuple[Operator, Operator]:
    """(1 - gamma) I + Qf inner and its transpose (Qf symmetric: :mod:`replearn.qfilter`)."""

    def f(x):
        return x if qf is None else qf(x)

    def T(x):
        return (1 - gamma) * x + f(inner(x))

    def Tt(x):
        return (1 - gamma) * x + inner_t(f(x))

    return T, Tt


# -- the fast check: frozen-time frequency responses (replearn.frozen) and diagonal blocks ----
def _frozen_model_ilc(controller: Any, task: Task, indices: np.ndarray, fresh: bool) -> Frozen:
    """Norm-optimal's or gradient's :class:`Frozen` map.

    ``fresh``: without resetting the law (its reset linearises the whole trial and finds
    sigma = ||G kp|| by power iteration, several trials' worth on a Panda): the same loop,
    weights and filter as its reset makes, with sigma the largest frozen-time gain
    ||Q^1/2 G(e^jw) kp|| at the postures -- the lifted map's norm as the trial grows long
    (within a few % of the law's own sigma; the verdict does not hinge on it). Without
    ``reset``: the law's own figures, after its reset.
    """
    from replearn.controllers.gradient import Gradient
    from replearn.controllers.norm_optimal import NormOptimal
    from replearn.qfilter import make_qfilter
    from replearn.trial_model import closed_loop

    n, o = task.model.dof, controller.options
    if fresh:
        loop = closed_loop(task, o.kp, o.kd, o.bandwidth)
        kp = loop.kp
        Q = np.broadcast_to(np.asarray(o.q, float), (n,)).copy()
        A, B = {}, {}
        for i in indices:
            Ai, Bi = step_jacobian(loop.plant, loop.x_ref[i], loop.u_ref[i], task.dt)
            A[int(i)], B[int(i)] = Ai - Bi @ loop.K, Bi
        K, qf = loop.K, make_qfilter(o.qfilter, task.dt, o.bandwidth)
    else:
        G = controller.model_1
        A = {int(i): G.A[i] for i in indices}
        B = {int(i): G.B[i] for i in indices}
        kp, Q, K, qf = controller.kp, controller.Q, G.K, controller.qfilter

    def gram(i, z):
        Gz = fz.response(i, z)[:, :n, :]  # |z| = 1: the factor z of G cancels in G^H G
        return np.einsum("fki,k,fkj->fij", Gz.conj(), Q, Gz)

    if fresh:
        w = np.concatenate([[0.0], np.geomspace(2 * np.pi / task.trajectory.steps, np.pi, 60)])
        z = np.exp(1j * w)
        fz = Frozen(A, B, K, n, lambda i, z: z, None, 0.0, None, kp, task.dt)
        sigma = max(
            float(np.linalg.svd(gram(i, z) * kp[None, :, None] * kp[None, None, :],
                                compute_uv=False).max())
            for i in _samples(task.trajectory.steps, POSTURES)
            if int(i) in A
        ) ** 0.5  # fmt: skip
    else:
        sigma = controller.sigma
    if isinstance(controller, NormOptimal):
        scale = sigma**2 / kp**2
        S, R = o.s * scale, o.r * scale
        W = S + R

        def inner(i, z):
            GQG = gram(i, z)
            return -np.linalg.solve(GQG + np.diag(W), GQG + np.diag(R))

        def whole(i, z):  # I - H^-1 (G^H Q G + R) = H^-1 S
            return np.linalg.solve(
                gram(i, z) + np.diag(W), np.broadcast_to(np.diag(S), (z.size, n, n))
            )

    elif isinstance(controller, Gradient):
        Wg = 1.0 / kp**2
        beta = (1.0 / sigma**2 if o.beta is None else o.beta) if fresh else controller.beta

        def inner(i, z):
            return -beta * gram(i, z) / Wg[None, :, None]

    else:
        raise NotCheckable(f"no frequency form of '{controller.name}'")
    fz = Frozen(A, B, K, n, inner, None, o.forgetting, qf, kp, task.dt, selfadjoint=True)
    if isinstance(controller, NormOptimal):
        fz.whole = whole
    return fz


def frozen_operator(
    controller: Controller, task: Task, indices: np.ndarray, fresh: bool = True
) -> Frozen:
    """The law's :class:`Frozen` map at the samples ``indices``.

    ``fresh``: the law has not been reset on ``task`` (it is, but for norm-optimal and
    gradient, see :func:`_frozen_model_ilc`); False: it has been (by
    :func:`learning_operator`).

    Raises:
        NotCheckable: as :func:`learning_operator`.
    """
    name = getattr(controller, "name", "")
    if name in REASONS:
        raise NotCheckable(REASONS[name])
    from replearn.controllers.arimoto import Arimoto
    from replearn.controllers.norm_optimal import ModelILC
    from replearn.controllers.pd_feedforward import PDFeedforward

    n = task.model.dof
    if isinstance(controller, ModelILC):
        return _frozen_model_ilc(controller, task, indices, fresh)
    if isinstance(controller, PDFeedforward):
        if fresh:
            controller.reset(task)
        A, B, K = _frozen_rigid(task, controller.kp, controller.kd, indices)
        beta = controller.beta

        def inner(i, z):
            return -beta * np.einsum("ks,fsj->fkj", K, fz.response(i, z))

        def diagonal(i):
            return np.zeros((n, n))  # fb_i does not see ff_i: the one-step delay

        fz = Frozen(
            A, B, K, n, inner, diagonal, _forgetting(controller), _qfilter(controller),
            np.asarray(controller.kp, float), task.dt,
        )  # fmt: skip
        return fz
    if isinstance(controller, Arimoto):
        if fresh:
            controller.reset(task)
        A, B, K = _frozen_rigid(task, controller.kp, controller.kd, indices)
        Gamma, Phi, dt = controller.Gamma, controller.Phi, task.dt
        half = 2 * n // 2

        def inner(i, z):
            X = fz.response(i, z)
            dv = X[:, half : half + n, :]  # dv_i; dv_{i+1} is z dv_i
            lead = (z - 1.0)[:, None, None] * Gamma[i] / dt + z[:, None, None] * Phi[i]
            return -np.einsum("ks,fsj->fkj", K, X) - lead @ dv

        def diagonal(i):
            return -(Gamma[i] / dt + Phi[i]) @ B[i][half : half + n]

        fz = Frozen(
            A, B, K, n, inner, diagonal, _forgetting(controller), _qfilter(controller),
            np.asarray(controller.kp, float) if np.any(controller.kp) else np.ones(n), task.dt,
        )  # fmt: skip
        return fz
    raise NotCheckable(
        REASONS.get(
            name,
            f"its update is not a linear map of the last trial that replearn knows "
            f"('{name}': adaptive within the trial, or nonlinear in the error)",
        )
    )


__all__ = ["CheckResult", "check", "learning_operator", "spectral_radius"]
