"""The learning map of a law frozen in time: its frequency response at postures of the motion.

What :mod:`replearn.check` computes fast, and what chooses a learning gain
(:func:`auto_gain`); it knows no law, so the laws can use it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.trial_model import feedback_matrix, model_plant, step_jacobian

#: a norm this close above 1 is 1 (T = I to rounding where the loop or the Q-filter passes
#: nothing): non-increasing, the monotone verdict.
ROUNDING = 1e-12

#: frozen postures along the motion for the fast norm, and points of its frequency grid.
POSTURES = 5
FREQUENCIES = 160


@dataclass
class Frozen:
    """The law's learning map at sample i, frozen in time (see :func:`replearn.check.check`).

    ``inner(i, z)`` gives the law's learning term T - (1 - gamma) I, before the Q-filter, as a
    transfer matrix at the points z of the unit circle, (F, dof, dof); ``diagonal(i)`` its
    lifted diagonal block (None when the law is not causal, i.e. T is not lower-triangular).
    """

    A: dict[int, np.ndarray]
    B: dict[int, np.ndarray]
    K: np.ndarray
    dof: int
    inner: Callable[[int, np.ndarray], np.ndarray]
    diagonal: Callable[[int], np.ndarray] | None
    gamma: float
    qfilter: Any
    metric: np.ndarray
    dt: float
    selfadjoint: bool = False
    #: I + inner(i, z) computed directly where that keeps digits the sum would lose.
    whole: Callable[[int, np.ndarray], np.ndarray] | None = None

    def at(self, i: int, z: np.ndarray, q: np.ndarray) -> np.ndarray:
        """T(z) = (1 - gamma) I + q inner(z) at sample i, q the Q-filter's gain."""
        eye = np.eye(self.dof)
        q = q[:, None, None]
        if self.whole is not None:
            return (1.0 - self.gamma - q) * eye + q * self.whole(i, z)
        return (1.0 - self.gamma) * eye + q * self.inner(i, z)

    def frequency_norm(
        self, indices: np.ndarray, count: int, radius: bool = True
    ) -> tuple[float, float, dict[str, float]]:
        """Max over postures and frequencies of ||D^-1 T(e^jw) D|| and of rho(T(e^jw)).

        ``radius`` False: the second is not computed (0).

        The grid: 0, then ``count - 1`` points spaced geometrically from one cycle per
        trial to the Nyquist frequency pi (rad/sample).
        """
        N = max(self.B) + 1
        w = np.concatenate([[0.0], np.geomspace(min(2 * np.pi / N, np.pi), np.pi, count - 1)])
        z = np.exp(1j * w)
        q = np.ones_like(w) if self.qfilter is None else self.qfilter.response(w)
        D = self.metric
        best, rho, where = -1.0, 0.0, {}
        for i in indices:
            T = self.at(int(i), z, q)
            sig = np.linalg.svd(T / D[None, :, None] * D[None, None, :], compute_uv=False)[:, 0]
            k = int(np.argmax(sig))
            if sig[k] > best:
                dt = self.dt
                best = float(sig[k])
                where = {"norm_at_hz": float(w[k] / (2 * np.pi * dt)), "norm_at_sample": int(i)}
            if radius:
                rho = max(rho, float(np.abs(np.linalg.eigvals(T)).max()))
        return best, rho, where

    def lifted_radius(self, indices: np.ndarray, norm: float) -> tuple[float | None, str]:
        """Rho of the lifted T where its structure gives it exactly (else None).

        A causal law without Q-filter (pd-feedforward, Arimoto's) has a block
        lower-triangular T, whose eigenvalues are those of its diagonal blocks T_ii: the
        largest spectral radius of these, at ``indices``. A law that is self-adjoint in the
        kp metric (norm-optimal, gradient, without Q-filter): rho = the norm.
        """
        if self.qfilter is not None:
            return None, ""
        eye = np.eye(self.dof)
        if self.diagonal is not None:
            rho = max(
                float(
                    np.abs(np.linalg.eigvals((1 - self.gamma) * eye + self.diagonal(int(i)))).max()
                )
                for i in indices
            )
            return rho, f"the lifted diagonal blocks at {len(indices)} samples"
        if self.selfadjoint:
            return norm, "the norm (T is self-adjoint in the kp metric)"
        return None, ""

    def response(self, i: int, z: np.ndarray) -> np.ndarray:
        """(zI - A_i)^-1 B_i, (F, ns, dof)."""
        A, B = self.A[i], self.B[i]
        ns = A.shape[0]
        M = z[:, None, None] * np.eye(ns)[None] - A[None]
        return np.linalg.solve(M, np.broadcast_to(B, (z.size, *B.shape)).astype(complex))


def _samples(N: int, count: int) -> np.ndarray:
    return np.unique(np.linspace(0, N - 1, min(count, N)).round().astype(int))


def _frozen_rigid(task: Task, kp, kd, indices) -> tuple[dict, dict, np.ndarray]:
    """A_i - B_i K and B_i of the rigid nominal model along q_d at the given samples only."""
    plant, tr, robot = model_plant(task.model), task.trajectory, task.model
    K = feedback_matrix(np.asarray(kp, float), np.asarray(kd, float), 2 * robot.dof)
    A, B = {}, {}
    for i in indices:  # desired_reference's (q_d, q_d') and inverse dynamics, at i only
        x = np.concatenate([tr.q[i], tr.v[i]])
        u = robot.inverse_dynamics(tr.q[i], tr.v[i], tr.a[i])
        Ai, Bi = step_jacobian(plant, x, u, task.dt)
        A[int(i)], B[int(i)] = Ai - Bi @ K, Bi
    return A, B, K


def _forgetting(controller: Controller) -> float:
    return float(getattr(controller.options, "forgetting", 0.0) or 0.0)


def _qfilter(controller: Controller) -> Any:
    return getattr(controller, "qfilter", None)


#: the gain margin of a model-chosen learning gain: the gain could be 1 / (1 - 0.1) times
#: larger and still be monotone on the nominal model.
AUTO_MARGIN = 0.1


def auto_gain(
    controller: Controller,
    task: Task,
    margin: float = AUTO_MARGIN,
    *,
    corrections: tuple[np.ndarray, np.ndarray] | None = None,
) -> float:
    """The learning gain the trial model chooses (``beta=auto``, ``gamma=auto``...).

    The largest g whose predicted contraction sup_w ||D^-1 T_g(e^jw) D|| over the frozen
    postures (:func:`check`'s fast norm) is <= 1, times 1 - ``margin``: the gain keeps a
    gain margin of 1 / (1 - margin) of monotone convergence on the nominal model. T_g is
    affine in g, (1 - gamma) I + Q(w) (F0 + g F1), so F0 and F1 are found once:

    - pd-feedforward: g = beta, F0 = 0, F1 = F, the PD's change; called from its reset
      (``controller.kp``, ``kd``, ``qfilter`` set);
    - Arimoto's: g scales Gamma and Phi together (``corrections`` = (Gamma, Phi) per
      sample at g = 1), F0 = F, F1 = the correction.

    No g in the search range is monotone (pd-feedforward on a coupled arm whose gravity
    stiffness is of the order of kp: ||I - beta F|| > 1 at a few Hz for every beta): the
    largest g whose worst frequency grows by at most ``margin`` per trial, and a
    ReplearnWarning says so. ``controller.qfilter`` None: no filter.
    """
    import warnings

    from replearn.errors import ReplearnWarning

    N, n = task.trajectory.steps, task.model.dof
    idx = _samples(N, POSTURES)
    A, B, K = _frozen_rigid(task, controller.kp, controller.kd, idx)
    w = np.concatenate([[0.0], np.geomspace(min(2 * np.pi / N, np.pi), np.pi, FREQUENCIES - 1)])
    z = np.exp(1j * w)
    qf = getattr(controller, "qfilter", None)
    q = (np.ones_like(w) if qf is None else qf.response(w))[:, None, None]
    gamma = _forgetting(controller)
    probe = Frozen(A, B, K, n, lambda i, z: z, None, 0.0, None, np.ones(n), task.dt)
    parts = []
    arimoto = corrections is not None
    for i in idx:
        X = probe.response(int(i), z)
        F = -np.einsum("ks,fsj->fkj", K, X)
        if arimoto:
            dv = X[:, n : 2 * n, :]
            Gam, Phi = corrections[0][i], corrections[1][i]
            lead = (z - 1.0)[:, None, None] * Gam / task.dt + z[:, None, None] * Phi
            parts.append((F, -lead @ dv))
        else:
            parts.append((np.zeros_like(F), F))
    D = np.asarray(controller.kp, float)
    D = D if np.all(D > 0) else np.ones(n)
    eye = np.eye(n)

    def norm(g: float) -> float:
        worst = 0.0
        for F0, F1 in parts:
            T = (1.0 - gamma) * eye + q * (F0 + g * F1)
            sig = np.linalg.svd(T / D[None, :, None] * D[None, None, :], compute_uv=False)
            worst = max(worst, float(sig[:, 0].max()))
        return worst

    top = 2.0 if not arimoto else 4.0
    grid = np.linspace(top / 40, top, 40)
    norms = np.array([norm(g) for g in grid])
    bound = 1.0 + ROUNDING
    ok = np.flatnonzero(norms <= bound)
    if ok.size == 0:
        bound = 1.0 + margin
        ok = np.flatnonzero(norms <= bound)
        g = float(grid[ok[-1]]) if ok.size else float(grid[0])
        warnings.warn(
            f"{getattr(controller, 'name', '')}: no learning gain in (0, {top:g}] converges "
            f"monotonically on the nominal model (smallest contraction {norms.min():.4g}); "
            f"using {g:.3g}, the largest whose worst frequency grows by at most "
            f"{margin:.0%} per trial.",
            ReplearnWarning,
            stacklevel=3,
        )
        return g
    lo = float(grid[ok[-1]])  # largest monotone grid point; bisect towards the next
    hi = float(grid[ok[-1] + 1]) if ok[-1] + 1 < grid.size else lo
    for _ in range(12):
        if hi - lo <= 1e-3 * hi:
            break
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if norm(mid) <= bound else (lo, mid)
    return (1.0 - margin) * lo
