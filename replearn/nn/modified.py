"""The thesis's modified back-propagation, section 7.3: least squares output, secant hidden layers.

Readings of the thesis, our choices and what was measured: ``docs/readings.md``
(replearn.nn.modified).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import LinAlgError, cho_factor, cho_solve

from replearn.errors import ReplearnError
from replearn.nn.network import Network
from replearn.nn.training import (
    EpochStep,
    TrainReport,
    check_count,
    check_positive,
    run_epochs,
)


def train(
    net: Network,
    X: object,
    Y: object,
    *,
    epochs: int = 100,
    target_mse: float | None = None,
    refit_scaling: bool = False,
    alpha: float = 1.0,
    mu: float = 0.999,
    gamma: float = 1e3,
    batch_size: int = 50,
    secant: bool = True,
    shuffle: bool = True,
    seed: int = 0,
) -> TrainReport:
    """Train ``net`` in place with the modified algorithm (7.10)-(7.26).

    Warm-starting is training an already trained network again: the weights are continued,
    the RLS prior is centred on the current output weights, and the scaling is kept unless
    ``refit_scaling``.

    Args:
        net: the network (trained in place).
        X: (N, n_in) inputs, caller's units.
        Y: (N, n_out) targets, caller's units.
        epochs: maximum number of passes over the data.
        target_mse: stop when the normalised MSE is at or below this.
        refit_scaling: fit the input/output standardisation again on this data.
        alpha: the constant of the step (7.20): the hidden weights of each layer move by a
            Euclidean length alpha / k at step k of a pass (standardised units). 0 trains the
            output layer alone.
        mu: forgetting factor of the RLS (7.25) per sample, in (0, 1]; 1 forgets nothing
            within a pass.
        gamma: P(0) = gamma^2 I (7.26); large means a weak prior on the output weights.
        batch_size: samples per step of the recursion; 1 is the thesis's per-sample form.
        secant: add the second-order correction (7.16)-(7.17) to the gradient recursion
            (7.15); False keeps the plain accumulated gradient.
        shuffle: visit the samples in a new random order each pass (from ``seed``).
            Trajectory data are strongly correlated in time; in time order the forgetting of
            the RLS would favour the end of the trajectory.
        seed: seed of the ``numpy.random.Generator`` of the visiting order.

    Returns:
        The per-epoch normalised MSE history and timing.

    Raises:
        ReplearnError: on bad data or parameters, or if training diverged.
    """
    alpha = check_positive("alpha", alpha, allow_zero=True)
    mu = check_positive("mu", mu)
    if mu > 1:
        raise ReplearnError(f"mu = {mu} is a forgetting factor and must be in (0, 1]")
    gamma = check_positive("gamma", gamma)
    batch_size = check_count("batch_size", batch_size)

    def make_step(net: Network) -> EpochStep:
        rng = np.random.default_rng(seed)

        def step(Xs: np.ndarray, Ys: np.ndarray) -> None:
            n_samples = Xs.shape[0]
            order = rng.permutation(n_samples) if shuffle else np.arange(n_samples)
            # Each pass restarts the recursion at k = 0 (section 7.3.3: step 2 runs k = 1..L
            # again and (7.26) gives the k = 0 values). W_j(0) is the current output layer
            # rather than a small epsilon, so a new pass or a warm start does not throw away
            # what was learnt; with gamma large the prior has little weight either way.
            R = np.eye(net.weights[-1].shape[0]) / gamma**2
            r = R @ net.weights[-1]
            hidden = _HiddenRecursion(alpha, secant)
            for k, first in enumerate(range(0, n_samples, batch_size), start=1):
                rows = order[first : first + batch_size]
                outs = net.forward_scaled(Xs[rows])
                H = np.column_stack([outs[-2], np.ones(rows.size)])  # h of (7.22), and bias
                # Step 3: the output layer, (7.25). The P_j of the thesis are the same matrix
                # for every output j (h_j does not depend on j), so one R serves all columns.
                # (7.21) prints W_j = [W_1j .. W_Nj] with i over the hidden nodes, transposed
                # against the W_ij "from j to i" of section 7.2; W_j is column j here.
                R, r = _rls_block(R, r, H, Ys[rows], mu)
                net.weights[-1] = _solve_spd(R, r)
                # Step 4: the hidden layers, with the error of the updated output layer.
                if len(net.weights) > 1 and alpha > 0:
                    outs[-1] = H @ net.weights[-1]
                    grads = net.gradient_scaled(outs, Ys[rows] - outs[-1])[:-1]
                    hidden.step(k, net.weights, grads)

        return step

    return run_epochs(
        "modified",
        net,
        X,
        Y,
        make_step,
        epochs=epochs,
        target_mse=target_mse,
        refit_scaling=refit_scaling,
    )


def _rls_block(
    R: np.ndarray, r: np.ndarray, H: np.ndarray, Y: np.ndarray, mu: float
) -> tuple[np.ndarray, np.ndarray]:
    """B consecutive steps of (7.25) in information form (R = P^-1, r = P^-1 W).

    Sample i of the block (0-based) is forgotten B - 1 - i times by the end of the block,
    and what came before the block B times: exactly what B single steps do.
    """
    n = H.shape[0]
    weights = mu ** np.arange(n - 1, -1, -1, dtype=float)
    HtL = H.T * weights
    return mu**n * R + HtL @ H, mu**n * r + HtL @ Y


def _solve_spd(R: np.ndarray, r: np.ndarray) -> np.ndarray:
    """W = R^-1 r for symmetric positive definite R, least squares if R is numerically singular."""
    if not (np.isfinite(R).all() and np.isfinite(r).all()):
        return np.full_like(r, np.nan)  # the epoch loop reports the divergence
    try:
        return cho_solve(cho_factor(R), r)
    except LinAlgError:
        # Only when forgetting has worn the prior away and the data leave some direction of
        # h unexcited; the minimum-norm answer does not invent weights in that direction.
        return np.linalg.lstsq(R, r, rcond=None)[0]


class _HiddenRecursion:
    """Step 4 of section 7.3.3 for every hidden layer: (7.15)-(7.18) and (7.20).

    Readings of the printed equations:

    * (7.12) and (7.18) print ``W(k+1) = W(k) + eta dJ/dW`` with g of (7.14) the gradient
      itself (not its negative as in (7.6)); that climbs the error. The descent
      ``W(k+1) = W(k) - eta [g(k) + dJ(k-1)/dW(k)]`` is used.
    * (7.16)-(7.17) are per weight (a diagonal second derivative). As printed, the numerator
      of (7.17) is dJ(k-1)/dW(k-1) - dJ(k-2)/dW(k-2), the difference of the gradients of two
      different sums; it contains the whole new gradient g(k-1), not only the change of the
      gradient with W, so it is mostly sampling noise, not curvature, and used unguarded it
      made training worse in our runs. The intended curvature of J(k-1) is positive near a
      minimum and the Taylor term of (7.16) is meant to be a correction, so the estimate is
      clipped at 0 and the correction at the size of the term it corrects, |dJ(k-1)/dW(k-1)|.
      (A cleaner reading, differencing the same samples' gradient at W(k-1) and W(k-2), is
      not computable from what the recursion keeps.) Where W(k-1) = W(k-2) it is 0.
    * (7.20) takes the Euclidean norm over the weights of one layer n (the superscript n is
      kept in the norm), so each layer moves by alpha / k.
    """

    def __init__(self, alpha: float, secant: bool) -> None:
        self.alpha = alpha
        self.secant = secant
        self.grad: list[np.ndarray] | None = None  # dJ(k-1)/dW(k-1)
        self.grad_before: list[np.ndarray] | None = None  # dJ(k-2)/dW(k-2)
        self.w: list[np.ndarray] | None = None  # W(k-1)
        self.w_before: list[np.ndarray] | None = None  # W(k-2)

    def step(self, k: int, weights: list[np.ndarray], g: list[np.ndarray]) -> None:
        """Move the hidden ``weights`` (all but the last array) in place.

        Args:
            k: step number within the pass, from 1.
            weights: the network's weight arrays.
            g: gradient (7.14) of this block's squared error for each hidden layer.
        """
        now = [w.copy() for w in weights[:-1]]
        if self.grad is None:
            grad = g  # J(1) = e(1)^T e(1)
        else:
            grad = []
            for n, gn in enumerate(g):
                total = gn + self.grad[n]  # (7.15) with the zeroth-order part of (7.16)
                if self.secant and self.grad_before is not None:
                    total += self._correction(n, now[n])
                grad.append(total)
        for n, dn in enumerate(grad):
            norm = np.linalg.norm(dn)
            if norm > 0:
                weights[n] -= (self.alpha / k) / norm * dn  # (7.18) with eta of (7.20)
        self.grad_before, self.grad = self.grad, grad
        self.w_before, self.w = self.w, now

    def _correction(self, n: int, w_now: np.ndarray) -> np.ndarray:
        """Second-order term of (7.16) with the curvature (7.17), guarded as explained above."""
        assert self.w is not None and self.w_before is not None
        assert self.grad is not None and self.grad_before is not None
        dw_before = self.w[n] - self.w_before[n]
        curvature = np.divide(
            self.grad[n] - self.grad_before[n],
            dw_before,
            out=np.zeros_like(dw_before),
            where=dw_before != 0,
        )
        limit = np.abs(self.grad[n])
        return np.clip(np.maximum(curvature, 0.0) * (w_now - self.w[n]), -limit, limit)
