"""Gradient ILC: u_{k+1} = u_k - beta W^-1 G_k^T Q e_k, steepest descent of ||e_{k+1}||_Q^2.

e = q - q_d at samples 1..N, G_k the trial model (:mod:`replearn.analysis.trial_model`)
re-linearised along the last trial, with the PD of the law closed around it, as for
:class:`replearn.controllers.norm_optimal.NormOptimal`. W = diag(kp)^-2 measures a torque in
units of the PD's stiffness (the metric of the norm-optimal law's S), so the descent is in
"radians of held error" on every joint alike (with the usual sign convention, the textbook
u_{k+1} = u_k + beta G^T e for e = y_d - y, in that metric).

On the nominal model the error contracts as (I - beta G W^-1 G^T Q) per trial: monotonically
for 0 < beta < 2 / ||G||^2 (the Q- and W-weighted norm, by power iteration at reset).
Default beta = 1 / ||G||^2: the direction of the largest gain is learned in one trial, the
others at 1 - (sigma_j / sigma)^2 per trial -- slower than norm-optimal, which inverts the
gain, but one G^T per trial and no solve. Q-filter, forgetting and limits (here a clip of
the feedforward so that fb + ff stays within the effort limits, no QP) as norm-optimal's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replearn.analysis.frozen import FrozenTerm
from replearn.analysis.trial_model import TrialModel
from replearn.controllers.base import Task
from replearn.controllers.norm_optimal import ModelILC, ModelILCOptions
from replearn.core.trial import Trial
from replearn.options import number


@dataclass(frozen=True)
class GradientOptions(ModelILCOptions):
    """Gradient ILC's step and the shared model-ILC options."""

    owner = "controller 'gradient'"

    beta: float | None = number(
        None,
        unit="rad^2",
        help="step; monotone on the nominal model for beta < 2 / ||G||^2",
        auto="1 / ||G||^2, power iteration",
        low=0.0,
        low_open=True,
    )


class Gradient(ModelILC):
    """u_{k+1} = u_k - beta kp^2 G^T Q e_k, G re-linearised along the last trial."""

    name = "gradient"
    summary = "gradient ILC u += -beta G^T Q e on the re-linearised trial model, with PD"
    source = (
        "D. H. Owens, J. J. Hatonen, S. Daley, Robust monotone gradient-based discrete-time "
        "iterative learning control, Int. J. Robust Nonlinear Control 19 (2009)"
    )
    Options = GradientOptions
    options: GradientOptions

    def reset(self, task: Task) -> None:
        """Beta from ||G kp||^2 when not given."""
        super().reset(task)
        self.W = 1.0 / self.kp**2
        b = self.options.beta
        self.beta = 1.0 / self.sigma**2 if b is None else b

    def back_off(self, factor: float) -> bool:
        """The step beta times ``factor``."""
        self.beta = self.beta * factor
        return True

    def step(self, G: TrialModel, e: np.ndarray, u: np.ndarray, trial: Trial) -> np.ndarray:
        """-beta W^-1 G^T Q e."""
        return -self.beta * G.adjoint(self.Q * e) / self.W

    def learning_operator(self, G: TrialModel, plant: TrialModel | None = None):
        """T = I - beta W^-1 G^T Q G_p (then filter and forgetting), G_p = ``plant`` or G."""
        Gp = G if plant is None else plant

        def inner(x):
            return -self.beta * G.adjoint(self.Q * Gp.apply(x)) / self.W

        def inner_t(x):
            return -self.beta * Gp.adjoint(self.Q * G.apply(x / self.W))

        return self._wrap(inner, inner_t)

    def frozen_terms(
        self,
        gram: FrozenTerm,
        kp: np.ndarray,
        sigma: float,
        fresh: bool,
        cross: FrozenTerm | None = None,
    ) -> tuple[FrozenTerm, FrozenTerm | None]:
        """-beta W^-1 G^H Q G_p, frozen (beta from the frozen sigma when the law is fresh).

        G_p the plant's G where ``cross`` gives G^H Q G_p (the check's band), else G.
        """
        Wg = 1.0 / kp**2
        b = self.options.beta
        beta = (1.0 / sigma**2 if b is None else b) if fresh else self.beta

        product = gram if cross is None else cross

        def inner(i: int, z: np.ndarray) -> np.ndarray:
            return -beta * product(i, z) / Wg[None, :, None]

        return inner, None
