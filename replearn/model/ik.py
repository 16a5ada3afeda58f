"""The one inverse-kinematics solver: minimum-norm Gauss-Newton steps on a residual."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from replearn.errors import UnreachableError
from replearn.model.robot import Robot

#: how far the frame may be from its target for the IK to count as solved, m (and rad).
POSE_TOLERANCE = 1e-9


class Solution(NamedTuple):
    """What :func:`gauss_newton` reached.

    Attributes:
        q: the last posture, rad.
        converged: whether max |miss| fell below the tolerance.
        miss: the smallest max |miss| reached (m for positions, rad for rotations).
    """

    q: np.ndarray
    converged: bool
    miss: float


def gauss_newton(
    miss: Callable[[np.ndarray], np.ndarray],
    jacobian: Callable[[np.ndarray], np.ndarray],
    q: np.ndarray,
    *,
    tol: float,
    iterations: int = 100,
    max_step: float = 0.5,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
    backtrack: bool = False,
    rcond: float = 1e-10,
) -> Solution:
    """Drive ``miss(q)`` (what is left to move, d miss / dq = -``jacobian``) to zero.

    Each step is the minimum-norm least-squares step J^+ miss (a redundant robot moves as
    little as it can), scaled so that no joint moves more than ``max_step`` rad at once (near
    a singular posture the step is huge), and clipped to [lower, upper]. With ``backtrack``
    the step is halved up to three times when it does not reduce max |miss|, and the search
    stops when none does.
    """
    q = np.asarray(q, float).copy()
    best = np.inf
    for _ in range(iterations):
        e = miss(q)
        size = float(np.max(np.abs(e)))
        best = min(best, size)
        if size < tol:
            return Solution(q, True, size)
        step = np.linalg.lstsq(jacobian(q), e, rcond=rcond)[0]
        step *= min(1.0, max_step / max(float(np.max(np.abs(step))), 1e-300))
        if not backtrack:
            q = q + step if lower is None else np.clip(q + step, lower, upper)
            continue
        for scale in (1.0, 0.5, 0.25, 0.125):
            trial = q + scale * step
            if lower is not None:
                trial = np.clip(trial, lower, upper)
            if np.max(np.abs(miss(trial))) < size:
                break
        else:
            break
        q = trial
    return Solution(q, False, best)


def solve_pose(
    robot: Robot,
    frame: str,
    target: np.ndarray,
    guess: np.ndarray,
    rotation: np.ndarray | None = None,
    *,
    iterations: int = 100,
) -> np.ndarray:
    """Joint positions that put ``frame`` at ``target`` (m), from ``guess``, within the limits.

    With ``rotation`` (3 x 3) the frame's orientation is held too (log of the rotation
    error, rad), through the frame's 6-row Jacobian.

    Raises:
        UnreachableError: the target is out of reach from ``guess``.
    """
    lim = robot.limits
    target = np.asarray(target, float)

    def miss(q: np.ndarray) -> np.ndarray:
        e = target - robot.frame_position(q, frame)
        if rotation is None:
            return e
        return np.concatenate([e, pin.log3(rotation @ robot.frame_rotation(q, frame).T)])

    def jacobian(q: np.ndarray) -> np.ndarray:
        J = robot.frame_jacobian(q, frame)
        return J if rotation is not None else J[:3]

    start = np.clip(np.asarray(guess, float), lim.lower, lim.upper)
    found = gauss_newton(
        miss,
        jacobian,
        start,
        tol=POSE_TOLERANCE,
        iterations=iterations,
        lower=lim.lower,
        upper=lim.upper,
    )
    if not found.converged:
        raise UnreachableError(
            f"{robot.name}: cannot put '{frame}' at {np.round(target, 4).tolist()} m (missed "
            f"by {found.miss:.3g}): out of reach or beyond the joint limits."
        )
    return found.q


def seeded_guesses(
    robot: Robot, near: np.ndarray, tries: int, *, box: str = "limits", spread: float = 0.6
) -> list[np.ndarray]:
    """``near`` and ``tries`` seeded perturbations of it by ``spread`` rad (seed 0).

    Each is clipped to the joint limits (``box='limits'``) or, where a joint is unlimited,
    to [-pi, pi] (``box='finite'``).
    """
    lim = robot.limits
    lower, upper = lim.lower, lim.upper
    if box == "finite":
        lower = np.where(np.isfinite(lower), lower, -np.pi)
        upper = np.where(np.isfinite(upper), upper, np.pi)
    rng = np.random.default_rng(0)
    near = np.asarray(near, float)
    return [near] + [
        np.clip(near + spread * rng.standard_normal(robot.dof), lower, upper) for _ in range(tries)
    ]


def conditioning(robot: Robot, frame: str, q: np.ndarray) -> float:
    """sigma_min / sigma_max of the frame's position Jacobian in the directions it moves.

    The directions the frame never moves in (a planar arm's normal) are left out, so 0 means
    singular and 1 isotropic.
    """
    s = np.linalg.svd(robot.frame_jacobian(q, frame)[:3], compute_uv=False)
    s = s[s > 1e-6 * max(s[0], 1e-12)] if s[0] > 0 else s
    return float(s[-1] / s[0]) if s.size and s[0] > 0 else 0.0
