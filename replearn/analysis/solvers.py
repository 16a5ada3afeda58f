"""The norm-optimal step on a trial model: Riccati recursion, CG, and the effort-limited QP.

Each minimises J(du) = ||e + G du||_Q^2 + ||du||_W^2 + 2 r^T du over one trial (the
norm-optimal ILC update of Amann, Owens and Rogers): exactly by the Riccati recursion of the
trial model's state space, iteratively by conjugate gradients on the lifted operator, and
within the effort limits by an interior-point method on the structured problem (OSQP on the
sparse QP as a cross-check). Readings: ``docs/readings.md`` (replearn.controllers.norm_optimal).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lapack
from threadpoolctl import ThreadpoolController

from replearn.analysis.trial_model import TrialModel
from replearn.errors import ReplearnWarning, optional_import

_THREADPOOLS: list[ThreadpoolController] = []  # found once: finding them reads every library


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """BLAS and LAPACK (NumPy's and SciPy's OpenBLAS) on one thread within the block.

    The update's dense operations are small (a regressor of N dof rows by 10 dof columns,
    matrices of the state's size): their threads cost more than they share, most of all on
    a machine whose cores are busy (docs/readings.md, replearn.controllers.norm_optimal).
    """
    if not _THREADPOOLS:
        _THREADPOOLS.append(ThreadpoolController())
    with _THREADPOOLS[0].limit(limits=1, user_api="blas"):
        yield


class Riccati:
    """The LQ form of the norm-optimal step on one trial model, its gains computed once.

    Minimises sum_i ||e_{i+1} + C dx_{i+1}||_Q^2 + ||du_i||_W^2 + 2 r_i^T du_i on the
    closed-loop trial model dx_{i+1} = A_i dx_i + B_i du_i, dx_0 = 0, C dx = link positions:
    the backward Riccati recursion of the value x^T P_i x + 2 p_i^T x, then the forward pass
    du_i = -K_i dx_i - k_i. The matrix part (P_i, K_i) does not depend on e or r, so it is
    done once here, O(N ns^3); each :meth:`solve` is then O(N ns^2), as cheap as G.

    Args:
        G: the trial model.
        Q: error weight per joint, (dof,).
        W: weight of du per joint (S + R), (dof,).
    """

    def __init__(self, G: TrialModel, Q: np.ndarray, W: np.ndarray) -> None:
        with one_blas_thread():
            self._factor(G, np.asarray(Q, float), np.asarray(W, float))

    def _factor(self, G: TrialModel, Q: np.ndarray, W: np.ndarray) -> None:
        A, B = G.A, G.B
        N, n, ns = G.steps, G.dof, G.states
        self.G, self.Q = G, Q
        KH = np.empty((N, n, ns + n))  # [Kx_i | H_i^-1]
        self.PB = np.empty((N, ns, n))
        # [A_i B_i]^T P [A_i B_i] holds A^T P A, B^T P A and B^T P B in one product
        AB = np.concatenate([A, B], axis=2)
        Wd = np.diag(W)
        rhs = np.zeros((n, ns + n))  # H [Kx | H^-1] = [B^T P A | I]: one Cholesky solve
        rhs[:, ns:] = np.eye(n)
        diagonal = np.arange(n) * (ns + 1)  # the link positions' diagonal of P, flat
        P = np.zeros((ns, ns))
        for i in range(N - 1, -1, -1):
            P.reshape(-1)[diagonal] += Q  # the output term of sample i + 1
            PAB = P.dot(AB[i])
            Z = AB[i].T.dot(PAB)
            H = Z[ns:, ns:] + Wd
            rhs[:, :ns] = Z[ns:, :ns]
            _, X, info = lapack.dposv(H, rhs)
            if info != 0:  # not positive definite to rounding: LU instead
                X = np.linalg.solve(H, rhs)
            KH[i], self.PB[i] = X, PAB[:, ns:]
            # P_i = A^T P A - A^T P B H^-1 B^T P A, made symmetric
            P = Z[:ns, :ns] - Z[:ns, ns:].dot(X[:, :ns])
            P += P.T
            P *= 0.5
        self.Kx, self.Hinv = KH[:, :, :ns], KH[:, :, ns:]
        # the recursions of solve as p_i = M_i p'_i + d_i and x_{i+1} = (A - B Kx) x_i + b_i
        At = A.transpose(0, 2, 1)
        self.AtL = At @ (self.PB @ self.Hinv)  # A^T P B H^-1
        self.M = At - self.AtL @ B.transpose(0, 2, 1)
        self.Acl = A - B @ self.Kx

    def solve(self, e: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Du for the error e (samples 1..N) and the linear weight r (both (N, dof))."""
        G = self.G
        B = G.B
        N, n, ns = G.steps, G.dof, G.states
        w = np.zeros((N, ns))
        w[:, :n] = self.Q * e
        d = -(self.AtL @ r[..., None])[..., 0]
        pp = np.empty((N, ns))  # p after sample i's output term
        p = np.zeros(ns)
        M = self.M
        for i in range(N - 1, -1, -1):
            p = pp[i] = p + w[i]
            p = M[i].dot(p) + d[i]
        kf = (self.Hinv @ ((B.transpose(0, 2, 1) @ pp[..., None])[..., 0] + r)[..., None])[..., 0]
        b = -(B @ kf[..., None])[..., 0]
        xs = np.empty((N, ns))
        x = np.zeros(ns)
        Acl = self.Acl
        for i in range(N):
            xs[i] = x
            x = Acl[i].dot(x) + b[i]
        return -(self.Kx @ xs[..., None])[..., 0] - kf


def riccati_step(
    G: TrialModel,
    e: np.ndarray,
    u: np.ndarray,
    Q: np.ndarray,
    W: np.ndarray,
    R: np.ndarray,
) -> np.ndarray:
    """Exact norm-optimal step: the minimiser of J by :class:`Riccati`, r = R u.

    Args:
        G: the trial model.
        e: error at samples 1..N, (N, dof).
        u: the current feedforward, (N, dof) (it enters only through R).
        Q: error weight per joint, (dof,).
        W: weight of du per joint, S + R, (dof,).
        R: weight of u per joint, (dof,).
    """
    return Riccati(G, Q, W).solve(e, R * u)


def cg_step(
    G: TrialModel,
    e: np.ndarray,
    u: np.ndarray,
    Q: np.ndarray,
    W: np.ndarray,
    R: np.ndarray,
    iterations: int = 300,
    tolerance: float = 1e-10,
) -> tuple[np.ndarray, dict[str, float]]:
    """The same minimiser by conjugate gradients on (G^T Q G + W) du = -(G^T Q e + R u).

    Preconditioned by W^-1 (in the variable z = W^(1/2) du the operator is I + W^-1/2 G^T Q G
    W^-1/2, whose small eigenvalues are exactly 1). Returns du and {iterations, residual}.
    """

    def H(x):
        return G.adjoint(Q * G.apply(x)) + W * x

    b = -(G.adjoint(Q * e) + R * u)
    x = np.zeros_like(b)
    res = b.copy()
    z = res / W
    d = z.copy()
    rz = float(np.sum(res * z))
    b_norm = float(np.linalg.norm(b)) or 1.0
    done = 0
    for k in range(1, iterations + 1):
        done = k
        Hd = H(d)
        alpha = rz / float(np.sum(d * Hd))
        x += alpha * d
        res -= alpha * Hd
        if np.linalg.norm(res) <= tolerance * b_norm:
            break
        z = res / W
        rz_new = float(np.sum(res * z))
        d = z + (rz_new / rz) * d
        rz = rz_new
    return x, {"iterations": done, "residual": float(np.linalg.norm(res) / b_norm)}


def qp_step(
    G: TrialModel,
    e: np.ndarray,
    u: np.ndarray,
    fb: np.ndarray,
    Q: np.ndarray,
    W: np.ndarray,
    R: np.ndarray,
    effort: np.ndarray,
    max_iter: int = 4000,
) -> tuple[np.ndarray, dict[str, Any]]:
    """The norm-optimal update with |u + du + fb - K dx| <= effort, by OSQP (``qp=osqp``).

    Variables z = (du_0..du_{N-1}, dx_1..dx_N); equality rows dx_{i+1} - A_i dx_i - B_i du_i =
    0; bound rows on the predicted total command. Joints without a finite limit are left
    free.

    Raises:
        ReplearnError: OSQP is not installed (``pip install replearn[qp]``).
    """
    osqp = optional_import("osqp", "qp", "--gain qp=osqp")
    A, B, K = G.A, G.B, G.K
    N, n, ns = G.steps, G.dof, G.states
    nu, nx = N * n, N * ns
    # cost 1/2 z^T P z + c^T z
    P = sp.diags(np.concatenate([np.tile(2 * W, N), np.tile(np.r_[2 * Q, np.zeros(ns - n)], N)]))
    c = np.concatenate([2 * (R * u).ravel(), np.hstack([2 * Q * e, np.zeros((N, ns - n))]).ravel()])
    # dynamics: dx_{i+1} - A_i dx_i - B_i du_i = 0, rows i*ns..(i+1)*ns
    eye_x = sp.eye(nx, format="csr")
    sub_A = sp.block_diag([A[i] for i in range(1, N)], format="csr") if N > 1 else None
    shift = sp.lil_matrix((nx, nx))
    if sub_A is not None:
        shift[ns:, : nx - ns] = sub_A
    dyn_x = eye_x - shift.tocsr()
    dyn_u = -sp.block_diag([B[i] for i in range(N)], format="csr")
    # total command at sample i: du_i - K dx_i (dx_0 = 0 at i = 0)
    Kblocks = sp.lil_matrix((nu, nx))
    if N > 1:
        Kblocks[n:, : nx - ns] = sp.block_diag([K] * (N - 1))
    cmd_x = -Kblocks.tocsr()
    cmd_u = sp.eye(nu, format="csr")
    finite = np.tile(np.isfinite(effort), N)
    cmd_x, cmd_u = cmd_x[finite], cmd_u[finite]
    Acon = sp.vstack([sp.hstack([dyn_u, dyn_x]), sp.hstack([cmd_u, cmd_x])], format="csc")
    base = (u + fb).ravel()[finite]
    lim = np.tile(effort, N)[finite]
    lower = np.concatenate([np.zeros(nx), -lim - base])
    upper = np.concatenate([np.zeros(nx), lim - base])
    solver = osqp.OSQP()
    solver.setup(
        sp.csc_matrix(P),
        c,
        Acon,
        lower,
        upper,
        verbose=False,
        eps_abs=1e-7,
        eps_rel=1e-7,
        max_iter=max_iter,
        polishing=True,
    )
    result = solver.solve()
    status = str(result.info.status)
    info = {"status": status, "iterations": int(result.info.iter)}
    if result.x is None or status not in ("solved", "solved inaccurate"):
        # Fallback: the unconstrained step projected on the box of the feedforward that
        # keeps ff + (last trial's feedback) within the limits.
        warnings.warn(
            f"effort-limited norm-optimal QP: OSQP says '{status}' after {info['iterations']} "
            "iterations; using the unconstrained step clipped to the limits instead.",
            ReplearnWarning,
            stacklevel=3,
        )
        du = riccati_step(G, e, u, Q, W, R)
        hi = np.where(np.isfinite(effort), effort, np.inf)
        du = np.clip(u + du, -hi - fb, hi - fb) - u
        info["fallback"] = "clipped unconstrained step"
        return du, info
    du = np.asarray(result.x[:nu]).reshape(N, n)
    return du, info


class CommandLQ:
    """The norm-optimal step as an LQ problem in the predicted change of the command.

    v_i = du_i - K dx_i, the change of the total command (feedforward plus the feedback the
    model predicts), drives the model open loop, dx_{i+1} = (A_i + B_i K) dx_i + B_i v_i, and
    du_i = v_i + K dx_i. In v the stage cost of J gets cross terms,

        ||v_i + K dx_i||_W^2 + 2 r_i^T (v_i + K dx_i) + (v_i - t_i)^T D_i (v_i - t_i),

    (the last, diagonal D_i >= 0 per sample and joint, is the interior-point barrier's
    Hessian of :func:`limited_step`), so the Riccati recursion is the general one: gain
    H_i^-1 (B_i^T P A_i + W K), H_i = W + D_i + B_i^T P B_i, P_i = K^T W K + A_i^T P A_i -
    (..)^T H_i^-1 (..). Why v and not du: the box is then on the variable itself, and a
    large D_i (a bound nearly active) only enlarges H_i; in du it would enter as D K^T K
    minus an almost equal term, losing digits. With D = 0 this is the same minimiser as
    :class:`Riccati` (a test checks it).
    """

    def __init__(self, G: TrialModel, Q: np.ndarray, W: np.ndarray, D: np.ndarray) -> None:
        N, n, ns = G.steps, G.dof, G.states
        K, B = G.K, G.B
        self.G, self.Q, self.D = G, np.asarray(Q, float), np.asarray(D, float)
        self.Ao = G.A + B @ K
        W = np.asarray(W, float)
        WK = W[:, None] * K
        KWK = K.T @ WK
        P = np.zeros((ns, ns))
        self.Hinv = np.empty((N, n, n))
        self.gx = np.empty((N, n, ns))
        self.Kx = np.empty((N, n, ns))
        Qd = np.diag(self.Q)
        for i in range(N - 1, -1, -1):
            P[:n, :n] += Qd  # the output term of sample i + 1
            Ai, Bi = self.Ao[i], B[i]
            PA = P @ Ai
            H = Bi.T @ P @ Bi
            H[np.diag_indices(n)] += W + self.D[i]
            Hinv = np.linalg.inv(H)
            gx = Bi.T @ PA + WK
            self.Hinv[i], self.gx[i] = Hinv, gx
            self.Kx[i] = Hinv @ gx
            P = KWK + Ai.T @ PA - gx.T @ self.Kx[i]
            P = 0.5 * (P + P.T)

    def solve(self, e: np.ndarray, r: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The minimiser for error e (samples 1..N), linear weight r, target t: (v, du)."""
        G = self.G
        B, K = G.B, G.K
        N, n, ns = G.steps, G.dof, G.states
        ru = r - self.D * t
        qx = r @ K  # K^T r_i
        p = np.zeros(ns)
        kf = np.empty((N, n))
        for i in range(N - 1, -1, -1):
            p[:n] += self.Q * e[i]
            kf[i] = self.Hinv[i] @ (B[i].T @ p + ru[i])
            p = qx[i] + self.Ao[i].T @ p - self.gx[i].T @ kf[i]
        v = np.empty((N, n))
        du = np.empty((N, n))
        x = np.zeros(ns)
        for i in range(N):
            v[i] = -self.Kx[i] @ x - kf[i]
            du[i] = v[i] + K @ x
            x = self.Ao[i] @ x + B[i] @ v[i]
        return v, du


def _step_to_boundary(z: np.ndarray, dz: np.ndarray) -> float:
    """The largest a in (0, 1] with z + a dz >= 0 (z > 0)."""
    neg = dz < 0
    if not np.any(neg):
        return 1.0
    return float(min(1.0, np.min(-z[neg] / dz[neg])))


def _newton(lq: CommandLQ, e, r, finite, point, w1, w2):
    """One Newton direction of :func:`limited_step` (complementarity targets w1, w2)."""
    v, s1, s2, l1, l2, r1, r2 = point
    d1, d2 = l1 / s1, l2 / s2
    a = w1 / s1 - l1 - d1 * r1 - w2 / s2 + l2 + d2 * r2
    safe = np.where(lq.D > 0, lq.D, 1.0)
    t = np.where(finite, v + (l1 - l2 + a) / safe, 0.0)
    v_new, du_new = lq.solve(e, r, t)
    dv = v_new - v
    ds1, ds2 = dv + r1, -dv + r2
    dl1 = np.where(finite, (w1 - s1 * l1 - l1 * ds1) / s1, 0.0)
    dl2 = np.where(finite, (w2 - s2 * l2 - l2 * ds2) / s2, 0.0)
    step = min(
        _step_to_boundary(s1[finite], ds1[finite]),
        _step_to_boundary(s2[finite], ds2[finite]),
        _step_to_boundary(l1[finite], dl1[finite]),
        _step_to_boundary(l2[finite], dl2[finite]),
    )
    return dv, du_new, ds1, ds2, dl1, dl2, step


def limited_step(
    G: TrialModel,
    e: np.ndarray,
    u: np.ndarray,
    fb: np.ndarray,
    Q: np.ndarray,
    W: np.ndarray,
    R: np.ndarray,
    effort: np.ndarray,
    *,
    iterations: int = 60,
    tolerance: float = 1e-8,
) -> tuple[np.ndarray, dict[str, Any]]:
    """The norm-optimal update with |u + du + fb - K dx| <= effort: a Riccati interior point.

    Mehrotra's primal-dual predictor-corrector on the box lo <= v <= hi, lo = -effort - (u +
    fb), hi = effort - (u + fb), v = du - K dx (:class:`CommandLQ`), slacks s1 = v - lo,
    s2 = hi - v and multipliers l1, l2 >= 0. Each Newton step is the LQ problem with the
    barrier's Hessian D = l1 / s1 + l2 / s2 added on v: one Riccati factorisation and two
    solves (predictor, corrector), O(N ns^3). The residuals of the linear equations shrink by
    exactly (1 - step) each iteration; it stops when their product and the duality gap
    (which bounds how far J is from the constrained minimum) are below ``tolerance``
    (relative to J at du = 0). Joints without a finite limit are left free (D = 0).

    Returns du and {iterations, gap (relative), residual (relative), converged, active
    (samples x joints at a bound)}.
    """
    N, n = G.steps, G.dof
    finite = np.broadcast_to(np.isfinite(effort), (N, n))
    lim = np.where(np.isfinite(effort), effort, 1.0)
    base = u + fb
    lo = np.where(finite, -lim - base, -np.inf)
    hi = np.where(finite, lim - base, np.inf)
    r = R * u
    J0 = max(float(np.sum(Q * e**2)), 1e-300)  # J at du = 0, up to the R term
    floor = 1e-3 * lim  # slacks start at least this far inside
    v = np.zeros((N, n))
    s1 = np.where(finite, np.maximum(v - lo, floor), 1.0)
    s2 = np.where(finite, np.maximum(hi - v, floor), 1.0)
    g = np.abs(G.adjoint(Q * e) + r)
    lam0 = max(float(np.mean(g)), 1e-12)
    l1 = np.where(finite, lam0, 0.0)
    l2 = np.where(finite, lam0, 0.0)
    m = max(int(np.count_nonzero(finite)), 1)
    shrink, gap, done, converged = 1.0, np.inf, 0, False
    du = np.zeros((N, n))
    for k in range(1, iterations + 1):
        done = k
        r1 = np.where(finite, v - lo - s1, 0.0)
        r2 = np.where(finite, hi - v - s2, 0.0)
        mu = float(np.sum(s1 * l1 + s2 * l2)) / (2 * m)
        d1, d2 = l1 / s1, l2 / s2
        D = np.where(finite, d1 + d2, 0.0)
        lq = CommandLQ(G, Q, W, D)
        point = (v, s1, s2, l1, l2, r1, r2)
        zero = np.zeros((N, n))
        dv, _, ds1, ds2, dl1, dl2, a_aff = _newton(lq, e, r, finite, point, zero, zero)
        lower_gap = (s1 + a_aff * ds1) * (l1 + a_aff * dl1)
        mu_aff = float(np.sum(lower_gap + (s2 + a_aff * ds2) * (l2 + a_aff * dl2))) / (2 * m)
        sigma = (mu_aff / mu) ** 3 if mu > 0 else 0.0
        w1 = np.where(finite, sigma * mu - ds1 * dl1, 0.0)
        w2 = np.where(finite, sigma * mu - ds2 * dl2, 0.0)
        dv, du_full, ds1, ds2, dl1, dl2, a = _newton(lq, e, r, finite, point, w1, w2)
        a = min(1.0, 0.99 * a) if a < 1.0 else 1.0
        du = du + a * (du_full - du)
        v = v + a * dv
        s1 = np.where(finite, s1 + a * ds1, 1.0)
        s2 = np.where(finite, s2 + a * ds2, 1.0)
        l1, l2 = l1 + a * dl1, l2 + a * dl2
        shrink *= 1.0 - a
        gap = float(np.sum(s1 * l1 + s2 * l2)) / J0
        if shrink <= tolerance and gap <= tolerance:
            converged = True
            break
    # the box exactly: v clipped, du the command change v drives (du = v + K dx)
    v = np.clip(v, lo, hi)
    K, B = G.K, G.B
    Ao = G.A + B @ K
    du = np.empty((N, n))
    x = np.zeros(G.states)
    for i in range(N):
        du[i] = v[i] + K @ x
        x = Ao[i] @ x + B[i] @ v[i]
    info = {
        "iterations": done,
        "gap": gap,
        "residual": shrink,
        "converged": converged,
        "active": int(np.count_nonzero(finite & ((v <= lo + 1e-9 * lim) | (v >= hi - 1e-9 * lim)))),
    }
    return du, info
