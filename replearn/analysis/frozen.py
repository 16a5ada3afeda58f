"""A law's learning map frozen in time: its frequency response at postures of the motion.

:class:`Frozen` holds what a law gives of itself (its learning term as a transfer matrix, its
lifted diagonal blocks) and computes the figures :mod:`replearn.runs.check` reports; it knows
no law. A checkable law builds its own (:meth:`replearn.controllers.base.Controller.frozen_map`)
and its lifted learning map (``learning_map``); a law that cannot be checked raises
:class:`NotCheckable` with its reason.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from replearn.analysis.trial_model import (
    TrialModel,
    desired_reference,
    feedback_matrix,
    linearise,
    model_plant,
    step_jacobian,
)
from replearn.core.task import Task

#: a linear map of a trial's array, (steps, dof) -> (steps, dof).
Operator = Callable[[np.ndarray], np.ndarray]
#: a transfer matrix frozen at sample i, at points z of the unit circle: (i, z) -> (F, n, n).
FrozenTerm = Callable[[int, np.ndarray], np.ndarray]


class NotCheckable(Exception):
    """A law has no linear learning map that replearn knows; the message says why."""


#: a norm this close above 1 is 1 (T = I to rounding where the loop or the Q-filter passes
#: nothing): non-increasing, the monotone verdict.
ROUNDING = 1e-12

#: frozen postures along the motion for the fast norm, and points of its frequency grid.
POSTURES = 5
FREQUENCIES = 160


@dataclass
class Frozen:
    """The law's learning map at sample i, frozen in time (see :func:`replearn.runs.check.check`).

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


def samples(N: int, count: int) -> np.ndarray:
    """``count`` sample indices spread evenly over 0..N-1 (fewer where N is smaller)."""
    return np.unique(np.linspace(0, N - 1, min(count, N)).round().astype(int))


def frozen_rigid(task: Task, kp, kd, indices) -> tuple[dict, dict, np.ndarray]:
    """A_i - B_i K and B_i of the rigid model along q_d at the given samples only.

    The model is ``task.plant_robot`` (the nominal one unless the check's band says otherwise).
    """
    plant, tr, robot = model_plant(task.plant_robot), task.trajectory, task.plant_robot
    K = feedback_matrix(np.asarray(kp, float), np.asarray(kd, float), 2 * robot.dof)
    A, B = {}, {}
    for i in indices:  # desired_reference's (q_d, q_d') and inverse dynamics, at i only
        x = np.concatenate([tr.q[i], tr.v[i]])
        u = robot.inverse_dynamics(tr.q[i], tr.v[i], tr.a[i])
        Ai, Bi = step_jacobian(plant, x, u, task.dt)
        A[int(i)], B[int(i)] = Ai - Bi @ K, Bi
    return A, B, K


def rigid_model(task: Task, kp: np.ndarray, kd: np.ndarray) -> TrialModel:
    """G of the rigid model (``task.plant_robot``) along q_d with the PD (kp, kd)."""
    plant = model_plant(task.plant_robot)
    X, U = desired_reference(plant, task.trajectory)
    K = feedback_matrix(np.asarray(kp, float), np.asarray(kd, float), X.shape[1])
    return linearise(plant, X, U, K, task.dt)


def wrap(inner: Operator, inner_t: Operator, gamma: float, qf: Any) -> tuple[Operator, Operator]:
    """(1 - gamma) I + Qf inner and its transpose (Qf symmetric, :mod:`.controllers.qfilter`)."""

    def f(x: np.ndarray) -> np.ndarray:
        return x if qf is None else qf(x)

    def T(x: np.ndarray) -> np.ndarray:
        return (1 - gamma) * x + f(inner(x))

    def Tt(x: np.ndarray) -> np.ndarray:
        return (1 - gamma) * x + inner_t(f(x))

    return T, Tt
