"""The learning gain the frozen-time learning map chooses (``beta=auto``, ``gamma=auto``).

The map itself, :class:`replearn.analysis.frozen.Frozen`, knows no law; this module reads
a law's options (its forgetting, its Q-filter) for it.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from replearn.analysis.frozen import (
    FREQUENCIES,
    POSTURES,
    ROUNDING,
    Frozen,
    frozen_rigid,
    samples,
)
from replearn.controllers.base import Task
from replearn.controllers.qfilter import QFilter, forgetting_of

#: the gain margin of a model-chosen learning gain: the gain could be 1 / (1 - 0.1) times
#: larger and still be monotone on the nominal model.
AUTO_MARGIN = 0.1


class PDLearner(Protocol):
    """A law whose learning gain :func:`auto_gain` chooses: a PD and a learning term."""

    name: str
    kp: np.ndarray
    kd: np.ndarray
    options: Any
    qfilter: QFilter | None


def auto_gain(
    controller: PDLearner,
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

    task = task.nominal  # the gain is chosen on the law's model, never the check's band
    N, n = task.trajectory.steps, task.model.dof
    idx = samples(N, POSTURES)
    A, B, K = frozen_rigid(task, controller.kp, controller.kd, idx)
    w = np.concatenate([[0.0], np.geomspace(min(2 * np.pi / N, np.pi), np.pi, FREQUENCIES - 1)])
    z = np.exp(1j * w)
    qf = getattr(controller, "qfilter", None)
    q = (np.ones_like(w) if qf is None else qf.response(w))[:, None, None]
    gamma = forgetting_of(controller)
    probe = Frozen(A, B, K, n, lambda i, z: z, None, 0.0, None, np.ones(n), task.dt)
    parts = []
    arimoto = corrections is not None
    for i in idx:
        X = probe.response(int(i), z)
        F = -np.einsum("ks,fsj->fkj", K, X)
        if arimoto:
            dv = X[:, n : 2 * n, :]
            assert corrections is not None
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
