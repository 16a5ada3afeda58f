"""Per-sample back-propagation with a momentum term (7.19), the thesis's second baseline."""

from __future__ import annotations

from replearn.nn.backprop import per_sample_step
from replearn.nn.network import Network
from replearn.nn.training import TrainReport, check_positive, run_epochs


def train(
    net: Network,
    X: object,
    Y: object,
    *,
    epochs: int = 100,
    target_mse: float | None = None,
    refit_scaling: bool = False,
    eta: float = 0.005,
    alpha: float = 0.9,
    shuffle: bool = True,
    seed: int = 0,
) -> TrainReport:
    """Train ``net`` in place by back-propagation with momentum, one update per sample (7.19).

    W(k+1) = W(k) + eta g(k) + alpha [W(k) - W(k-1)]. The thesis says g is (7.14), the
    derivative of e^T e itself; with the plus sign that climbs the error, so g is read as
    in (7.6) (its negative half), which makes alpha = 0 the plain back-propagation (7.5).

    Args:
        net: the network (trained in place).
        X: (N, n_in) inputs, caller's units.
        Y: (N, n_out) targets, caller's units.
        epochs: maximum number of passes over the data.
        target_mse: stop when the normalised MSE is at or below this.
        refit_scaling: fit the input/output standardisation again on this data.
        eta: learning gain, for standardised inputs and targets.
        alpha: momentum coefficient, in [0, 1).
        shuffle: visit the samples in a new random order each pass (from ``seed``).
        seed: seed of the ``numpy.random.Generator`` of the visiting order.

    Returns:
        The per-epoch normalised MSE history and timing.

    Raises:
        ReplearnError: on bad data or parameters, or if training diverged.
    """
    eta = check_positive("eta", eta)
    alpha = check_positive("alpha", alpha, allow_zero=True)
    return run_epochs(
        "momentum",
        net,
        X,
        Y,
        per_sample_step(eta, alpha, shuffle, seed),
        epochs=epochs,
        target_mse=target_mse,
        refit_scaling=refit_scaling,
    )
