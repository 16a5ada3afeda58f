"""The options and the per-trial record of the model-based laws (norm-optimal, gradient).

Their update and analysis: :mod:`replearn.controllers.norm_optimal`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from replearn.controllers.pd import PDOptions
from replearn.core.trial import LawRecord
from replearn.options import Gain, integer, joints, number, switch, word


@dataclass(frozen=True)
class FitFigures:
    """How the model fitted to a trial (``identify``) did (:class:`replearn.analysis.identify.Fit`).

    Attributes:
        used: whether the update linearised the fitted model (else the nominal one).
        residual: the fit's torque residual (relative).
        nominal_residual: the nominal model's residual on the same trial.
        friction: whether the fit includes joint friction.
    """

    used: bool
    residual: float
    nominal_residual: float
    friction: bool


@dataclass
class NormOptimalRecord(LawRecord):
    """What a norm-optimal law records of a trial (trial 2 on: made by the last update).

    Attributes:
        predicted_rms_next: the RMS error the trial model predicted for this trial (rad).
        rms_this: the RMS error of the trial the prediction was made from (rad).
        model_fit: the fit of ``identify`` behind the update, or None.
    """

    predicted_rms_next: float | None = None
    rms_this: float | None = None
    model_fit: FitFigures | None = None


@dataclass(frozen=True)
class ModelILCOptions(PDOptions):
    """What the model-based laws share: the PD, the error weight, filter, forgetting, limits."""

    owner = "controller 'norm-optimal'"
    #: with sensor noise (api.build): the Q-filter at the loop's cutoff, no fit to noisy rates
    noise_defaults: ClassVar[dict[str, Any]] = {"qfilter": None, "identify": False}

    q: Gain = joints(1.0, unit="1/rad^2", help="weight of each joint's position error (Q)")
    qfilter: float | None = number(
        None,
        unit="Hz",
        help="zero-phase Q-filter cutoff on the update; 0 turns it off",
        auto="10 bandwidth / 2 pi, at most 0.2 Nyquist",
        low=0.0,
    )
    forgetting: float = number(
        0.0, help="gamma: pull towards u_1 each trial, u += -gamma (u - u_1)", low=0.0, high=1.0
    )
    relinearise: bool = switch(True, help="re-linearise the trial model along each last trial")
    midpoint: bool = switch(
        True,
        help="re-linearise a rigid robot with each step's Jacobians at its middle (one "
        "Pinocchio call a step, 1e-6 of the RK4 stages' four; not with limits); false: at "
        "the four stages",
    )
    identify: bool = switch(
        True,
        help="with relinearise: fit the model's inertial parameters (and joint friction "
        "where the bodies alone miss) to each last trial and linearise the fitted model; "
        "off with --noise",
    )
    limits: bool = switch(
        False, help="keep the total command within the URDF's effort limits (a QP)"
    )


@dataclass(frozen=True)
class NormOptimalOptions(ModelILCOptions):
    """Norm-optimal ILC: weights relative to the model (docs/readings.md)."""

    owner = "controller 'norm-optimal'"
    #: with sensor noise (api.build): the Q-filter at the loop's cutoff, s = 1 (small steps,
    #: so one linear step: docs/readings.md), no fit to noisy rates
    noise_defaults: ClassVar[dict[str, Any]] = {
        "qfilter": None,
        "s": 1.0,
        "identify": False,
        "model_steps": 1,
    }

    qfilter: float | None = number(
        0.0,
        unit="Hz",
        help="zero-phase Q-filter cutoff on the update; 0 (default) off, auto: model's",
        auto="10 bandwidth / 2 pi, at most 0.2 Nyquist",
        low=0.0,
    )
    s: float = number(
        1e-5,
        help="weight of the change of u, relative to ||G kp||^2 kp^-2 (S); 1 with --noise",
        low=0.0,
        low_open=True,
    )
    r: float = number(0.0, help="weight of u itself, relative like s (R); leaves a floor", low=0)
    solver: str = word("riccati", ("riccati", "cg"), help="exact Riccati recursion, or CG")
    model_steps: int = integer(
        2,
        help="Gauss-Newton steps per update on the model's own trials (riccati, no limits); "
        "1: the linear step",
        low=1,
    )
    qp: str = word(
        "interior",
        ("interior", "osqp"),
        help="limits=true: Riccati interior point, or OSQP (a cross-check; may not converge)",
    )
    qp_iterations: int = integer(60, help="most interior-point iterations (limits=true)", low=1)
    cg_iterations: int = integer(300, help="most CG iterations (solver=cg)", low=1)
