"""Convergence figures of the learning laws on the nominal model, and the warning when one fails."""

from __future__ import annotations

import warnings

import numpy as np

from replearn.errors import ReplearnWarning


def max_norm(matrices: np.ndarray) -> float:
    """max over the first axis of the 2-norm (largest singular value) of each matrix."""
    return float(np.max(np.linalg.norm(matrices, ord=2, axis=(1, 2))))


def warn_if_fails(value: float, condition: str, law: str, hint: str) -> None:
    """Warn (ReplearnWarning) when a convergence figure ``value`` is not below 1."""
    if not value < 1.0:
        warnings.warn(
            f"{law}: convergence condition {condition} < 1 fails on the nominal model along "
            f"the desired motion (it is {value:.3g}); the trials may not converge. {hint}",
            ReplearnWarning,
            stacklevel=3,
        )
