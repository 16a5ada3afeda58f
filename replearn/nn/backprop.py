"""Per-sample back-propagation (7.5), the baseline of chapter 7."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from replearn.errors import ReplearnError
from replearn.nn.network import Network
from replearn.nn.training import EpochStep, TrainReport, check_positive, run_epochs


def train(
    net: Network,
    X: object,
    Y: object,
    *,
    epochs: int = 100,
    target_mse: float | None = None,
    refit_scaling: bool = False,
    eta: float = 0.05,
    shuffle: bool = True,
    seed: int = 0,
) -> TrainReport:
    """Train ``net`` in place by back-propagation, one weight update per sample (7.5).

    W(l+1) = W(l) + eta g(l), with g(l) = e(l)^T dY(l)/dW the last form of (7.6): the
    negative of half the derivative of e^T e (the printed chain drops the factor 2; it is kept
    out so that eta means what it means in the thesis). All layers, output included.

    Args:
        net: the network (trained in place).
        X: (N, n_in) inputs, caller's units.
        Y: (N, n_out) targets, caller's units.
        epochs: maximum number of passes over the data.
        target_mse: stop when the normalised MSE is at or below this.
        refit_scaling: fit the input/output standardisation again on this data.
        eta: learning gain of (7.5), for standardised inputs and targets.
        shuffle: visit the samples in a new random order each pass (from ``seed``).
        seed: seed of the ``numpy.random.Generator`` of the visiting order.

    Returns:
        The per-epoch normalised MSE history and timing.

    Raises:
        ReplearnError: on bad data or parameters, or if training diverged.
    """
    eta = check_positive("eta", eta)
    return run_epochs(
        "backprop",
        net,
        X,
        Y,
        per_sample_step(eta, 0.0, shuffle, seed),
        epochs=epochs,
        target_mse=target_mse,
        refit_scaling=refit_scaling,
    )


def per_sample_step(
    eta: float, momentum: float, shuffle: bool, seed: int
) -> Callable[[Network], EpochStep]:
    """Epoch of per-sample updates W += eta g + momentum * (last change), (7.5) and (7.19).

    With ``momentum = 0`` it is (7.5). The last change is kept across epochs (the sequence
    of samples simply continues) but starts at zero in each call of a trainer.
    """
    if not 0.0 <= momentum < 1.0:
        raise ReplearnError(f"momentum alpha = {momentum} must be in [0, 1) to be stable")

    def make_step(net: Network) -> EpochStep:
        rng = np.random.default_rng(seed)
        change = [np.zeros_like(w) for w in net.weights]

        def step(Xs: np.ndarray, Ys: np.ndarray) -> None:
            order = rng.permutation(Xs.shape[0]) if shuffle else range(Xs.shape[0])
            for i in order:
                outs = net.forward_scaled(Xs[i : i + 1])
                # gradient_scaled is d(e^T e)/dW = -2 e^T dY/dW, so g of (7.6) is -1/2 of it.
                grads = net.gradient_scaled(outs, Ys[i : i + 1] - outs[-1])
                for w, c, gr in zip(net.weights, change, grads, strict=True):
                    c *= momentum
                    c -= (0.5 * eta) * gr
                    w += c

        return step

    return make_step
