"""Arimoto's first-generation learning laws, D-, P- and PD-type (2.1)-(2.4), on any robot.

Readings of the thesis, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.arimoto).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from replearn.analysis.frozen import Frozen, Operator, frozen_rigid, rigid_model
from replearn.controllers.base import Task, along_key, shared
from replearn.controllers.convergence import max_norm, warn_if_fails
from replearn.controllers.feedforward_ilc import (
    FeedforwardILC,
    FeedforwardILCOptions,
    nominal_inertia_along,
    velocity_error,
)
from replearn.controllers.qfilter import filtered_map, forgetting_of, qfilter_option
from replearn.core.trial import Trial
from replearn.model.gains import per_joint
from replearn.options import Gain, expand, joints, word

#: the default D gain: the gamma that minimises max |1 - gamma r| over r = M~/M in [1/2, 2]
#: (a true inertia 0.5x to 2x the model's), 2 / (1/2 + 2) = 0.8, where the condition (2.3)
#: is 0.6 at both ends (docs/readings.md, replearn.runs.check, the robust margin).
GAMMA = 2.0 / (0.5 + 2.0)


@dataclass(frozen=True)
class ArimotoOptions(FeedforwardILCOptions):
    """What every form of Arimoto's law (2.3) takes: the learning operator's form, the PD."""

    owner = "controller 'arimoto-*'"

    operator: str = word(
        "model",
        ("model", "diagonal"),
        help="learning operator: M~(q_d(t)) diag(gain), or a constant diagonal",
        equation="(2.3)",
    )


@dataclass(frozen=True)
class ArimotoDOptions(ArimotoOptions):
    """The D-type's options: the D gain Gamma."""

    owner = "controller 'arimoto-d'"

    gamma: Gain = joints(
        GAMMA,
        unit="1",
        help="D gain Gamma relative to the nominal inertia; 0.8 keeps |1 - gamma M~/M| <= 0.6 "
        "for a true inertia 0.5x to 2x the model's; 1 corrects a sample's whole acceleration "
        "error in one trial on the nominal model",
        equation="(2.3)",
    )


@dataclass(frozen=True)
class ArimotoPOptions(ArimotoOptions):
    """The P-type's options: the P gain Phi."""

    owner = "controller 'arimoto-p'"

    #: on by default: without it the error grows again after ~170 trials (docs/readings.md,
    #: "All day: defaults that hold"); qfilter=0 is (2.3) as printed.
    qfilter: float | None = qfilter_option(on=True)

    phi: Gain = joints(
        5.0,
        unit="1/s",
        help="P gain Phi relative to the nominal inertia (keep below about 1.4 bandwidth)",
        equation="(2.3)",
    )


@dataclass(frozen=True)
class ArimotoPDOptions(ArimotoDOptions, ArimotoPOptions):
    """The PD-type's options: both gains."""

    owner = "controller 'arimoto-pd'"

    #: off by default, as the D-type's: the PD-type holds over 600 trials without it
    #: (docs/readings.md, "All day: defaults that hold").
    qfilter: float | None = qfilter_option(on=False)


class Arimoto(FeedforwardILC):
    """Arimoto's law (2.3) with the velocity as output: D-, P- or PD-type by ``kind``.

    Learning operators (our choice; the thesis gives Gamma only as a matrix meeting the
    condition): with ``operator='model'`` Gamma(i) = M~(q_d(t_i)) diag(gamma) and
    Phi(i) = M~(q_d(t_i)) diag(phi), the nominal inertia along the desired motion, so that
    the condition is |1 - gamma| for the D-type on the nominal model and any robot gets the
    same rate without tuning; with ``operator='diagonal'`` they are constant diagonal
    matrices, Gamma = diag(gamma_j * mean_t M~_jj) (Arimoto's constant gain, scaled by the
    inertia each joint sees), for which the coupling of M makes the condition a real test.

    The form is the class's ``kind`` ('d', 'p' or 'pd'); the options, with their units and
    defaults, are the subclasses' ``Options`` (``replearn controllers NAME``).
    """

    #: 'd', 'p' or 'pd': which terms of (2.3) the law has.
    kind: ClassVar[str]
    equations = expand("(2.1)-(2.4)")
    Options = ArimotoOptions
    options: ArimotoOptions

    def reset(self, task: Task) -> None:
        """Resolve the learning operators and check (2.3)-1 on the nominal model."""
        super().reset(task)
        n, dt = task.model.dof, task.dt
        M = nominal_inertia_along(task)
        zero = np.zeros_like(M)
        use_d, use_p = "d" in self.kind, "p" in self.kind
        o: Any = self.options  # each form's options have the gains of its terms (gamma, phi)
        self.gamma = per_joint(o.gamma, n, "gamma") if use_d else np.zeros(n)
        self.phi = per_joint(o.phi, n, "phi") if use_p else np.zeros(n)
        self.Gamma = self._operator(M, self.gamma) if use_d else zero
        self.Phi = self._operator(M, self.phi) if use_p else zero
        # I - C B (Gamma + dt Phi) with C B = M~^-1 per unit of the D term (docs/readings.md).
        eye = np.eye(n)
        D = self.Gamma + dt * self.Phi
        self.condition = float(shared(  # once per (M~, D) in a process
            ("arimoto condition", along_key(None, M, D)),
            lambda: np.array(max_norm(eye - np.linalg.solve(M, D))),
        ))  # fmt: skip
        warn_if_fails(
            self.condition,
            "max_t ||I - C B Gamma||",
            f"{self.name} (2.3)",
            "Use 0 < gamma < 2 and dt * phi << 1 with operator=model (a constant diagonal "
            "operator ignores the coupling of M).",
        )

    def _operator(self, M: np.ndarray, rel: np.ndarray) -> np.ndarray:
        if self.options.operator == "model":
            return M * rel[None, None, :]  # M~ diag(rel)
        scale = rel * np.mean(np.diagonal(M, axis1=1, axis2=2), axis=0)
        return np.broadcast_to(np.diag(scale), M.shape).copy()

    def correction(self, trial: Trial) -> np.ndarray:
        """Gamma (e(i+1) - e(i)) / dt + Phi e(i+1), e the velocity error."""
        e = velocity_error(trial)
        dt = trial.desired.dt
        delta = np.zeros((trial.desired.steps, e.shape[1]))
        if "d" in self.kind:
            delta += np.einsum("ijk,ik->ij", self.Gamma, (e[1:] - e[:-1]) / dt)
        if "p" in self.kind:
            delta += np.einsum("ijk,ik->ij", self.Phi, e[1:])
        return delta

    def learning_map(self, task: Task) -> tuple[Operator, Operator]:
        """T - I = F - (Gamma D + Phi) dv/du for (2.3) with the velocity output."""
        self.reset(task)
        G = rigid_model(task, self.kp, self.kd)
        n, half = G.dof, G.states // 2
        Gamma, Phi, dt = self.Gamma, self.Phi, task.dt

        def corr(x: np.ndarray) -> np.ndarray:
            dv = G.velocity_change(x)
            return -(
                np.einsum("ijk,ik->ij", Gamma, (dv[1:] - dv[:-1]) / dt)
                + np.einsum("ijk,ik->ij", Phi, dv[1:])
            )

        def corr_t(w: np.ndarray) -> np.ndarray:
            gw = np.einsum("ikj,ik->ij", Gamma, w) / dt
            pw = np.einsum("ikj,ik->ij", Phi, w)
            wx = np.zeros((G.steps + 1, G.states))
            wx[1:, half : half + n] -= gw + pw
            wx[:-1, half : half + n] += gw
            return G.state_adjoint(wx)

        return filtered_map(
            self,
            lambda x: G.feedback_change(x) + corr(x),
            lambda x: G.feedback_adjoint(x) + corr_t(x),
        )

    def frozen_map(self, task: Task, indices: np.ndarray, fresh: bool = True) -> Frozen:
        """(2.3) frozen at ``indices``: the PD's change and -((z - 1) Gamma / dt + z Phi) dv."""
        if fresh:
            self.reset(task)
        n = task.model.dof
        A, B, K = frozen_rigid(task, self.kp, self.kd, indices)
        Gamma, Phi, dt = self.Gamma, self.Phi, task.dt

        def inner(i: int, z: np.ndarray) -> np.ndarray:
            X = fz.response(i, z)
            dv = X[:, n : 2 * n, :]  # dv_i; dv_{i+1} is z dv_i
            lead = (z - 1.0)[:, None, None] * Gamma[i] / dt + z[:, None, None] * Phi[i]
            return -np.einsum("ks,fsj->fkj", K, X) - lead @ dv

        def diagonal(i: int) -> np.ndarray:
            return -(Gamma[i] / dt + Phi[i]) @ B[i][n : 2 * n]

        fz = Frozen(
            A, B, K, n, inner, diagonal, forgetting_of(self), self.qfilter,
            np.asarray(self.kp, float) if np.any(self.kp) else np.ones(n), task.dt,
        )  # fmt: skip
        return fz


class ArimotoD(Arimoto):
    """D-type (2.3): u_{k+1} = u_k + Gamma e_k', e = q_d' - q', plus current-trial PD."""

    name = "arimoto-d"
    summary = "Arimoto D-type ILC u_{k+1} = u_k + Gamma e_k' on the velocity output (2.1)-(2.4)"
    kind = "d"
    Options = ArimotoDOptions
    options: ArimotoDOptions


class ArimotoP(Arimoto):
    """P-type (2.3): u_{k+1} = u_k + Phi e_k, e = q_d' - q'; with current-trial PD by default."""

    name = "arimoto-p"
    summary = "Arimoto P-type ILC u_{k+1} = u_k + Phi e_k on the velocity output (2.3)"
    kind = "p"
    equations = expand("(2.3)")
    Options = ArimotoPOptions
    options: ArimotoPOptions


class ArimotoPD(Arimoto):
    """PD-type (2.3): u_{k+1} = u_k + Gamma e_k' + Phi e_k on the velocity output."""

    name = "arimoto-pd"
    summary = "Arimoto PD-type ILC u_{k+1} = u_k + Gamma e_k' + Phi e_k, velocity output (2.3)"
    kind = "pd"
    equations = expand("(2.3)")
    Options = ArimotoPDOptions
    options: ArimotoPDOptions
