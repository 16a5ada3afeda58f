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
from replearn.plants.friction import STICTION_SPEED, FrictionPlant

#: the fit is used only where it explains the trial's torques to this fraction (relative RMS).
FIT_TOLERANCE = 1e-2
#: singular values of the scaled regressor below this fraction of the largest are not fitted.
RCOND = 1e-8
#: rows of the friction fit within this many stiction speeds of a reversal are left out.
REVERSAL = 10.0
#: a regressor column whose norm is below this fraction of the largest is not fitted.
UNEXCITED = 1e-9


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
    """

    robot: Robot
    residual: float
    start_residual: float
    used: bool
    why: str = ""
    damping: np.ndarray | None = None
    friction: np.ndarray | None = None

    def plant(self, joints: object | None = None) -> Plant:
        """The fitted robot as the plant it was fitted on (with its joint friction, if any)."""
        if self.damping is not None and self.friction is not None:
            return FrictionPlant(self.robot, self.damping, self.friction)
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


def fit_parameters(
    model: Robot,
    trial: Trial,
    joints: object | None = None,
    rcond: float = RCOND,
    friction: bool = True,
) -> Fit:
    """Least-squares inertial parameters of ``model``'s bodies from one trial's measurements.

    Each sample's row block is the joint-torque regressor at the midpoint of the sample,
    Y((q_i + q_{i+1})/2, (q'_i + q'_{i+1})/2, (q'_{i+1} - q'_i)/dt) theta = u_i (the
    midpoint rule of the held command, O(dt^2)); the model's armature is known, not fitted
    (its torque is taken off u). The columns are scaled to unit norm and the change from
    ``model``'s parameters is the minimum-norm least-squares one (singular values below
    ``rcond``): parameters the trial does not excite stay at the model's values. Where the
    rigid body alone misses :data:`FIT_TOLERANCE` and ``friction`` (rigid joints only), each
    joint's viscous damping D and Coulomb friction F_c of
    :class:`~replearn.plants.friction.FrictionPlant` are fitted with it (columns q'_j and
    tanh(q'_j / v_s), starting from zero; negative values are set to zero).
    """
    q, v = trial.q_measured, trial.v_measured
    dt = trial.desired.dt
    u = link_torque(trial, joints)
    qm, vm, a = 0.5 * (q[1:] + q[:-1]), 0.5 * (v[1:] + v[:-1]), (v[1:] - v[:-1]) / dt
    Y = model.regressors(qm, vm, a)
    b = (u - np.asarray(model.model.armature) * a).ravel()  # Y leaves the rotors out
    start = model.parameters
    size = max(float(np.linalg.norm(b)), 1e-300)
    start_residual = float(np.linalg.norm(Y @ start - b)) / size
    theta = _least_squares(Y, b, start, rcond)
    residual = float(np.linalg.norm(Y @ theta - b)) / size
    damping = coulomb = None
    friction = friction and not isinstance(joints, FlexibleJoints)
    if residual > FIT_TOLERANCE and friction:
        n = model.dof
        rows = np.arange(vm.shape[0] * n)
        D = np.zeros((rows.size, n))
        C = np.zeros((rows.size, n))
        D[rows, rows % n] = vm.ravel()
        C[rows, rows % n] = np.tanh(vm / STICTION_SPEED).ravel()
        A = np.hstack([Y, D, C])
        # samples where a joint's rate is near a reversal are left out (all the joints' rows:
        # the inertia couples them): there the friction torque jumps within the sample
        moving = (v[1:] * v[:-1] > 0) & (np.abs(vm) > REVERSAL * STICTION_SPEED)
        smooth = np.all(moving, axis=1)
        smooth[1:] &= smooth[:-1]  # and the sample after it
        keep = np.repeat(smooth, n)
        full = _least_squares(A[keep], b[keep], np.concatenate([start, np.zeros(2 * n)]), rcond)
        full[start.size :] = np.maximum(full[start.size :], 0.0)
        with_friction = float(np.linalg.norm(A @ full - b)) / size
        if with_friction < residual:
            theta, residual = full[: start.size], with_friction
            damping, coulomb = full[start.size : start.size + n], full[start.size + n :]
    if residual > FIT_TOLERANCE:
        why = (
            f"the rigid-body model{' with joint friction' if friction else ''} explains the "
            f"trial's torques to {residual:.1%} only (needs {FIT_TOLERANCE:.0%}): contact, "
            "unmodelled dynamics or torques the law did not apply"
        )
        return Fit(model, residual, start_residual, False, why)
    fitted = model.with_parameters(theta)
    for i in np.linspace(0, q.shape[0] - 1, 5).astype(int):
        if np.linalg.eigvalsh(fitted.mass_matrix(q[i]))[0] <= 0.0:
            why = f"the fitted M is not positive definite at t = {trial.t[i]:.3f} s"
            return Fit(model, residual, start_residual, False, why)
    return Fit(fitted, residual, start_residual, True, damping=damping, friction=coulomb)
