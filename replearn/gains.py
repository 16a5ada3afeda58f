"""Gains per joint: validation, and defaults scaled to the robot so that no tuning is needed."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from replearn.errors import ReplearnError
from replearn.robot import Robot


def per_joint(
    value: float | Sequence[float] | np.ndarray,
    dof: int,
    name: str,
    *,
    positive: bool = True,
    allow_zero: bool = False,
) -> np.ndarray:
    """A gain as one value per joint, from a scalar or a sequence of length ``dof``.

    Raises:
        ReplearnError: wrong length, not finite, or not positive (non-negative with
            ``allow_zero``).
    """
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(dof, float(arr))
    if arr.shape != (dof,):
        raise ReplearnError(
            f"gain {name} needs one value per joint ({dof}) or a single value; got "
            f"{arr.size} values."
        )
    if not np.all(np.isfinite(arr)):
        raise ReplearnError(f"gain {name} has a NaN or infinite value: {arr.tolist()}.")
    if positive:
        bad = arr < 0 if allow_zero else arr <= 0
        if np.any(bad):
            sign = ">= 0" if allow_zero else "> 0"
            raise ReplearnError(f"gain {name} must be {sign} on every joint; got {arr.tolist()}.")
    return arr


def joint_inertia(model: Robot, q: np.ndarray) -> np.ndarray:
    """The inertia each joint sees at q, diag M(q) (kg m^2, or kg for prismatic joints).

    Used to scale default gains: kp = w^2 M_ii and kd = 2 zeta w M_ii give every joint
    roughly the same bandwidth w whatever its size.
    """
    return np.diag(model.mass_matrix(q)).copy()


def default_pd(
    model: Robot, q: np.ndarray, bandwidth: float = 10.0, damping: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """(kp, kd) per joint for a closed-loop bandwidth (rad/s) and damping ratio."""
    m = joint_inertia(model, q)
    return bandwidth**2 * m, 2.0 * damping * bandwidth * m
