"""A model's inertial parameters fitted to a finished trial (Property 1: u = Y theta)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replearn.errors import ReplearnError
from replearn.plants.flexible import FlexibleJoints
from replearn.robot import Robot
from replearn.trial import Trial

#: the fit is used only where it explains the trial's torques to this fraction (relative RMS).
FIT_TOLERANCE = 1e-2
#: singular values of the scaled regressor below this fraction of the largest are not fitted.
RCOND = 1e-8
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
    """

    robot: Robot
    residual: float
    start_residual: float
    used: bool
    why: str = ""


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


def fit_parameters(
    model: Robot, trial: Trial, joints: object | None = None, rcond: float = RCOND
) -> Fit:
    """Least-squares inertial parameters of ``model``'s bodies from one trial's measurements.

    Each sample's row block is the joint-torque regressor at the midpoint of the sample,
    Y((q_i + q_{i+1})/2, (q'_i + q'_{i+1})/2, (q'_{i+1} - q'_i)/dt) theta = u_i (the
    midpoint rule of the held command, O(dt^2)); the model's armature is known, not fitted
    (its torque is taken off u). The columns are scaled to unit norm and the
    change from ``model``'s parameters is the minimum-norm least-squares one (singular values
    below ``rcond``): parameters the trial does not excite stay at the model's values.
    """
    q, v = trial.q_measured, trial.v_measured
    dt = trial.desired.dt
    u = link_torque(trial, joints)
    qm, vm, a = 0.5 * (q[1:] + q[:-1]), 0.5 * (v[1:] + v[:-1]), (v[1:] - v[:-1]) / dt
    Y = np.vstack([model.regressor(qm[i], vm[i], a[i]) for i in range(u.shape[0])])
    b = (u - np.asarray(model.model.armature) * a).ravel()  # Y leaves the rotors out
    start = model.parameters
    size = max(float(np.linalg.norm(b)), 1e-300)
    scale = np.linalg.norm(Y, axis=0)
    # columns at rounding level (a first moment along a vertical first axis, say) are left
    # at the model's value: scaled to unit norm they would be fitted to rounding errors
    excited = scale > UNEXCITED * scale.max()
    change, *_ = np.linalg.lstsq(Y[:, excited] / scale[excited], b - Y @ start, rcond=rcond)
    theta = start.copy()
    theta[excited] += change / scale[excited]
    residual = float(np.linalg.norm(Y @ theta - b)) / size
    start_residual = float(np.linalg.norm(Y @ start - b)) / size
    if residual > FIT_TOLERANCE:
        why = (
            f"the rigid-body model explains the trial's torques to {residual:.1%} only "
            f"(needs {FIT_TOLERANCE:.0%}): friction, contact or torques the law did not apply"
        )
        return Fit(model, residual, start_residual, False, why)
    fitted = model.with_parameters(theta)
    for i in np.linspace(0, q.shape[0] - 1, 5).astype(int):
        if np.linalg.eigvalsh(fitted.mass_matrix(q[i]))[0] <= 0.0:
            why = f"the fitted M is not positive definite at t = {trial.t[i]:.3f} s"
            return Fit(model, residual, start_residual, False, why)
    return Fit(fitted, residual, start_residual, True)
