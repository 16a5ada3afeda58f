"""A model's inertial parameters fitted to a finished trial (Property 1: u = Y theta)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replearn.analysis.trial_model import model_plant
from replearn.core.trial import Trial
from replearn.errors import ReplearnError
from replearn.model.robot import Robot
from replearn.plants.base import Plant
from replearn.plants.flexible import FlexibleJoints
from replearn.plants.friction import STICTION_SPEED, FrictionPlant, friction_torque

#: the fit is used only where it explains the trial's torques to this fraction (relative RMS).
FIT_TOLERANCE = 1e-2
#: singular values of the scaled regressor below this fraction of the largest are not fitted.
RCOND = 1e-8
#: rows of the friction fit within this many stiction speeds of a reversal are left out.
REVERSAL = 10.0
#: a regressor column whose norm is below this fraction of the largest is not fitted.
UNEXCITED = 1e-9
#: a fit with more columns (the armature, the friction) is kept over one with fewer only where
#: its residual is below this fraction of the other's.
RICHER = 0.5
#: a used fit that explains the torques to this fraction is not added to (what more columns
#: could explain is rounding and the midpoint rule's O(dt^2)).
EXPLAINED = 1e-6
#: the speeds v_s over which the fitted Coulomb friction's sign may be smoothed, rad/s: the
#: fit keeps the one that explains the trial best (a sharp one, or one as smooth as a
#: sigmoid identified on a real arm, 2 / s).
FIT_SPEEDS = (STICTION_SPEED, 0.01, 0.05, 0.2)
#: samples of a trial at which :meth:`Fit.residual_on` compares a fit's model with it.
CHECKED = 64


@dataclass(frozen=True)
class Fit:
    """A model fitted to one trial, and how well it and the model it started from explain it.

    Attributes:
        robot: the fitted robot, or the starting one where the fit is not used.
        residual: RMS of Y theta_fit - u over RMS of u (the fitted parameters).
        start_residual: the same for the starting model's parameters.
        used: the fit met :data:`FIT_TOLERANCE` and gave a positive-definite M along the trial.
        why: why it was not used ('' when used).
        damping, friction: the fitted joint friction (N m s/rad, N m), or None.
        stiction_speed: v_s of the fitted Coulomb friction's sign, rad/s.
    """

    robot: Robot
    residual: float
    start_residual: float
    used: bool
    why: str = ""
    damping: np.ndarray | None = None
    friction: np.ndarray | None = None
    stiction_speed: float = STICTION_SPEED

    def residual_on(self, trial: Trial, joints: object | None = None) -> float:
        """This fit's relative torque residual on another trial, at :data:`CHECKED` samples.

        The model of the fit (Y theta + I_a q'' + D q' + F_c tanh(q'/v_s)) at the midpoints of
        samples spread over ``trial``, against the torque that reached the links there.
        """
        q, v = trial.q_measured, trial.v_measured
        at = np.unique(np.linspace(0, q.shape[0] - 2, CHECKED).astype(int))
        qm, vm = 0.5 * (q[at + 1] + q[at]), 0.5 * (v[at + 1] + v[at])
        a = (v[at + 1] - v[at]) / trial.desired.dt
        tau = (self.robot.regressors(qm, vm, a) @ self.robot.parameters).reshape(a.shape)
        tau += np.asarray(self.robot.model.armature, float) * a
        if self.damping is not None and self.friction is not None:
            tau += friction_torque(self.damping, self.friction, vm, self.stiction_speed)
        u = link_torque(trial, joints)[at]
        return float(np.linalg.norm(tau - u)) / max(float(np.linalg.norm(u)), 1e-300)

    def plant(self, joints: object | None = None) -> Plant:
        """The fitted robot as the plant it was fitted on (with its joint friction, if any)."""
        if self.damping is not None and self.friction is not None:
            return FrictionPlant(self.robot, self.damping, self.friction, self.stiction_speed)
        return model_plant(self.robot, joints)


def link_torque(trial: Trial, joints: object | None = None) -> np.ndarray:
    """The torque that reached the links over each sample, N m, (N, dof).

    Rigid: the applied command (held over the sample). Flexible joints: the spring torque
    K (theta - q) at the sample's midpoint (:class:`~replearn.plants.flexible.FlexibleJoints`).
    """
    if isinstance(joints, FlexibleJoints):
        if trial.motor_q is None:
            raise ReplearnError("fitting a flexible robot needs the trial's motor positions.")
        deflection = trial.motor_q - trial.q_measured
        return joints.stiffness * 0.5 * (deflection[1:] + deflection[:-1])
    return trial.u


def _least_squares(A: np.ndarray, b: np.ndarray, start: np.ndarray, rcond: float) -> np.ndarray:
    """Start plus the minimum-norm least-squares change on the unit-norm excited columns."""
    scale = np.linalg.norm(A, axis=0)
    # columns at rounding level (a first moment along a vertical first axis, say) are left
    # at their start: scaled to unit norm they would be fitted to rounding errors
    excited = scale > UNEXCITED * scale.max()
    change, *_ = np.linalg.lstsq(A[:, excited] / scale[excited], b - A @ start, rcond=rcond)
    out = start.copy()
    out[excited] += change / scale[excited]
    return out


def _nonnegative_tail(
    A: np.ndarray, b: np.ndarray, start: np.ndarray, rcond: float, low: int
) -> np.ndarray:
    """:func:`_least_squares` with the entries from ``low`` on kept >= 0.

    Those that come out negative are set to zero and the rest fitted again, until none
    does (an active set that only grows: at most one pass per such entry).
    """
    zero = np.zeros(start.size, bool)
    base = start.copy()
    base[low:] = np.maximum(base[low:], 0.0)
    for _ in range(start.size - low + 1):
        free = ~zero
        out = np.where(zero, 0.0, base)
        out[free] = _least_squares(A[:, free], b - A[:, zero] @ out[zero], base[free], rcond)
        negative = np.zeros(start.size, bool)
        negative[low:] = out[low:] < 0.0
        if not negative.any():
            return out
        zero |= negative
    return out


def _diagonal(x: np.ndarray) -> np.ndarray:
    """Per joint j a column holding x[:, j] on joint j's rows and 0 elsewhere, (S dof, dof)."""
    S, n = x.shape
    rows = np.arange(S * n)
    out = np.zeros((rows.size, n))
    out[rows, rows % n] = x.ravel()
    return out


def _relative(A: np.ndarray, p: np.ndarray, b: np.ndarray, size: float) -> float:
    return float(np.linalg.norm(A @ p - b)) / size


def fit_parameters(
    model: Robot,
    trial: Trial,
    joints: object | None = None,
    rcond: float = RCOND,
    friction: bool = True,
) -> Fit:
    """Least-squares inertial parameters, armature and joint friction from one trial.

    Each sample's row block is the joint-torque regressor at the midpoint of the sample,
    Y((q_i + q_{i+1})/2, (q'_i + q'_{i+1})/2, (q'_{i+1} - q'_i)/dt) theta = u_i - I_a q''
    (the midpoint rule of the held command, O(dt^2)), I_a the model's armature. The columns
    are scaled to unit norm and the change from ``model``'s parameters is the minimum-norm
    least-squares one (singular values below ``rcond``): parameters the trial does not
    excite stay at the model's values. Each fit is used where it explains the torques to
    :data:`FIT_TOLERANCE` with an M positive definite along the trial. Rigid joints: each
    joint's armature I_a (the rotors' inertia reflected through the gears, kg m^2,
    Pinocchio's ``model.armature``; a column q''_j, from the model's, kept >= 0) is fitted
    with the bodies too (unless the bodies' fit is used and within :data:`EXPLAINED`);
    where neither is used and ``friction``, each joint's viscous
    damping D and Coulomb friction F_c of
    :class:`~replearn.plants.friction.FrictionPlant` too (columns q'_j and tanh(q'_j / v_s),
    from zero, kept >= 0), v_s the one of :data:`FIT_SPEEDS` that explains the trial best.
    A fit with more columns is kept only where its residual is below :data:`RICHER` of the
    one it adds to (used or not).
    """
    q, v = trial.q_measured, trial.v_measured
    dt = trial.desired.dt
    u = link_torque(trial, joints)
    qm, vm, a = 0.5 * (q[1:] + q[:-1]), 0.5 * (v[1:] + v[:-1]), (v[1:] - v[:-1]) / dt
    rigid = not isinstance(joints, FlexibleJoints)
    armature = np.asarray(model.model.armature, float)
    Y = model.regressors(qm, vm, a)
    nb = Y.shape[1]
    b = (u - armature * a).ravel()  # Y leaves the rotors out
    size = max(float(np.linalg.norm(b)), 1e-300)
    start = model.parameters
    start_residual = _relative(Y, start, b, size)
    theta = _least_squares(Y, b, start, rcond)
    fit = _checked(model, trial, theta, nb, False, _relative(Y, theta, b, size), start_residual)
    if not rigid or (fit.used and fit.residual < EXPLAINED):
        return fit
    # the rotors: Property 1 with the armature, u = Y theta + I_a q''
    A, b = np.hstack([Y, _diagonal(a)]), u.ravel()
    start = np.concatenate([start, armature])
    p = _nonnegative_tail(A, b, start, rcond, nb)
    residual = _relative(A, p, b, size)
    # kept over the bodies alone only where it explains much more: a used fit of the bodies
    # may have unphysical ones taking the rotors' torque (and M indefinite off the trial)
    fit = _richer(fit, _checked(model, trial, p, nb, True, residual, start_residual))
    if fit.used or not friction:
        return fit
    n = model.dof
    # samples where a joint's rate is near a reversal are left out (all the joints' rows:
    # the inertia couples them): there a sharp friction torque jumps within the sample
    moving = (v[1:] * v[:-1] > 0) & (np.abs(vm) > REVERSAL * STICTION_SPEED)
    smooth = np.all(moving, axis=1)
    smooth[1:] &= smooth[:-1]  # and the sample after it
    keep = np.repeat(smooth, n)
    D = _diagonal(vm)
    best: tuple[float, float, np.ndarray] | None = None
    for speed in FIT_SPEEDS:
        Af = np.hstack([A, D, _diagonal(np.tanh(vm / speed))])
        pf = _nonnegative_tail(Af[keep], b[keep], np.concatenate([start, np.zeros(2 * n)]),
                               rcond, nb)  # fmt: skip
        with_friction = _relative(Af, pf, b, size)
        if best is None or with_friction < best[0]:
            best = (with_friction, speed, pf)
    assert best is not None
    with_friction, speed, pf = best
    # only where it explains much more: the torques of a late measurement (a delay) are
    # explained a little better by friction, to the update's harm
    return _richer(fit, _checked(model, trial, pf, nb, True, with_friction, start_residual, speed))


def _richer(fit: Fit, richer: Fit) -> Fit:
    """``richer`` (more columns) where its residual is below :data:`RICHER` of ``fit``'s.

    Not where ``fit`` is used and ``richer`` is not (its M indefinite): the usable one stays.
    """
    if fit.used and not richer.used:
        return fit
    return richer if richer.residual < RICHER * fit.residual else fit


def _checked(
    model: Robot,
    trial: Trial,
    p: np.ndarray,
    nb: int,
    rotors: bool,
    residual: float,
    start_residual: float,
    speed: float | None = None,
) -> Fit:
    """The :class:`Fit` of p = (theta[, I_a[, D, F_c]]): I_a with ``rotors``, D, F_c with ``speed``.

    Used where it meets :data:`FIT_TOLERANCE` and gives a positive-definite M along the trial.
    """
    if residual > FIT_TOLERANCE:
        why = (
            f"the rigid-body model{' with joint friction' if speed else ''} explains the "
            f"trial's torques to {residual:.1%} only (needs {FIT_TOLERANCE:.0%}): contact, "
            "unmodelled dynamics or torques the law did not apply"
        )
        return Fit(model, residual, start_residual, False, why)
    n = model.dof
    fitted = model.with_parameters(p[:nb], armature=p[nb : nb + n] if rotors else None)
    q = trial.q_measured
    for i in np.linspace(0, q.shape[0] - 1, 5).astype(int):
        if np.linalg.eigvalsh(fitted.mass_matrix(q[i]))[0] <= 0.0:
            why = f"the fitted M is not positive definite at t = {trial.t[i]:.3f} s"
            return Fit(model, residual, start_residual, False, why)
    if speed is None:
        return Fit(fitted, residual, start_residual, True)
    damping, coulomb = p[nb + n : nb + 2 * n], p[nb + 2 * n :]
    return Fit(fitted, residual, start_residual, True, damping=damping, friction=coulomb,
               stiction_speed=speed)  # fmt: skip
