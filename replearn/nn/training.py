"""What every trainer shares: the report it returns and the epoch loop around its update."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from replearn.errors import ReplearnError
from replearn.nn.network import Network


@dataclass(frozen=True)
class TrainReport:
    """The outcome of one call of a trainer.

    Attributes:
        method: name of the trainer ("modified", "backprop", "momentum").
        history: normalised MSE on the training data after each epoch (one pass over the
            data); dimensionless, 1.0 is as good as predicting the mean.
        initial_mse: normalised MSE before the first epoch of this call.
        epochs: epochs run (0 if ``initial_mse`` already met the target).
        seconds: wall-clock time of the call, s. Kept here only, out of a trial's recorded
            results (it differs from run to run; the neural laws keep it in
            ``last_report``).
        target_mse: the requested stopping level, or None.
        reached_target: whether the last normalised MSE is at or below ``target_mse``.
    """

    method: str
    history: tuple[float, ...]
    initial_mse: float
    epochs: int
    seconds: float
    target_mse: float | None
    reached_target: bool

    @property
    def final_mse(self) -> float:
        """Normalised MSE after the last epoch (``initial_mse`` if no epoch ran)."""
        return self.history[-1] if self.history else self.initial_mse

    def __str__(self) -> str:
        goal = ""
        if self.target_mse is not None:
            reached = "reached" if self.reached_target else "not reached"
            goal = f", target {self.target_mse:.1e} {reached}"
        return (
            f"{self.method}: normalised MSE {self.initial_mse:.3e} -> {self.final_mse:.3e} "
            f"in {self.epochs} epochs, {self.seconds:.2f} s{goal}"
        )


EpochStep = Callable[[np.ndarray, np.ndarray], None]
"""One epoch of a trainer: updates ``net.weights`` in place from standardised (Xs, Ys)."""


def check_positive(name: str, value: float, *, allow_zero: bool = False) -> float:
    """Return ``value`` as float if it is finite and > 0 (>= 0 with ``allow_zero``)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan  # refused below, with the range it must be in
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        need = ">= 0" if allow_zero else "> 0"
        raise ReplearnError(f"{name} = {value!r} must be a finite number {need}")
    return v


def check_count(name: str, value: int, minimum: int = 1) -> int:
    """Return ``value`` if it is an integer >= ``minimum``."""
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
    if not ok or value < minimum:
        raise ReplearnError(f"{name} = {value!r} must be an integer >= {minimum}")
    return int(value)


def run_epochs(
    method: str,
    net: Network,
    X: object,
    Y: object,
    make_step: Callable[[Network], EpochStep],
    *,
    epochs: int,
    target_mse: float | None,
    refit_scaling: bool,
) -> TrainReport:
    """Validate data, fit the scaling if needed, and run epochs until done.

    The scaling is fitted on the first training of ``net`` (or when ``refit_scaling``), and
    kept otherwise so that a warm-started network keeps meaning the same thing. If the error
    becomes NaN or infinite the network (weights and scaling) is put back as it was.

    Args:
        method: trainer name for the report.
        net: the network, trained in place.
        X: (N, n_in) inputs in the caller's units.
        Y: (N, n_out) targets in the caller's units.
        make_step: builds the trainer's per-epoch update (it may keep state across epochs).
        epochs: maximum number of passes over the data.
        target_mse: stop as soon as the normalised MSE is at or below this; None runs all.
        refit_scaling: fit the input/output scaling again on this data.

    Returns:
        The report of this call.

    Raises:
        ReplearnError: on bad data or parameters, or if training diverged.
    """
    start = time.perf_counter()
    epochs = check_count("epochs", epochs)
    if target_mse is not None:
        target_mse = check_positive("target_mse", target_mse)
    X = net.check_inputs(X)
    Y = net.check_targets(Y, X.shape[0])
    saved = net.copy()
    if refit_scaling or not net.is_scaled:
        net.fit_scaling(X, Y)
    Xs, Ys = net.scale_inputs(X), net.scale_targets(Y)

    def nmse() -> float:
        E = Ys - net.forward_scaled(Xs)[-1]
        return float(np.mean(E * E))

    initial = nmse()
    history: list[float] = []
    reached = target_mse is not None and initial <= target_mse
    if not reached:
        step = make_step(net)
        for epoch in range(1, epochs + 1):
            with np.errstate(over="ignore", invalid="ignore"):
                step(Xs, Ys)
                err = nmse()
            if not math.isfinite(err):
                vars(net).update(vars(saved))
                raise ReplearnError(
                    f"{method} training diverged at epoch {epoch} (the error became {err}); "
                    "the network was put back as it was before this call; use a smaller "
                    "learning rate"
                )
            history.append(err)
            if target_mse is not None and err <= target_mse:
                reached = True
                break
    return TrainReport(
        method=method,
        history=tuple(history),
        initial_mse=initial,
        epochs=len(history),
        seconds=time.perf_counter() - start,
        target_mse=target_mse,
        reached_target=reached,
    )
