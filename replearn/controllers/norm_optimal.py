"""Norm-optimal ILC (Amann, Owens and Rogers) on the trial model of any robot.

Readings, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.norm_optimal).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence

import numpy as np

from replearn.analysis.frozen import (
    POSTURES,
    Frozen,
    FrozenTerm,
    Operator,
    samples,
)
from replearn.analysis.identify import EXPLAINED, Fit, fit_parameters
from replearn.analysis.solvers import (
    Riccati,
    cg_step,
    limited_step,
    one_blas_thread,
    qp_step,
)
from replearn.analysis.trial_model import (
    Loop,
    TrialModel,
    closed_loop,
    desired_reference,
    linearise,
    model_plant,
    power_norm,
    reusable,
    simulate_reference,
    step_jacobian,
    trial_model,
    trial_states,
)
from replearn.controllers.base import BatchCommand, Controller, TableCommand, Task, stacked
from replearn.controllers.model_ilc_options import (
    FitFigures,
    ModelILCOptions,
    NormOptimalOptions,
    NormOptimalRecord,
)
from replearn.controllers.qfilter import (
    QFilter,
    default_cutoff,
    filtered_map,
    forget,
    make_qfilter,
)
from replearn.core.trial import Trial
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.plants.base import Measurement
from replearn.plants.flexible import FlexiblePlant
from replearn.plants.rigid import RigidPlant

#: the Gauss-Newton step of ``model_steps`` is skipped where it would change du by less than
#: this fraction (estimated from the last one taken: that change grows as |du|^2).
REFINE_TOLERANCE = 1e-3

#: a step whose predicted RMS error is above this many times the last trial's is refused: a
#: norm-optimal step lowers the error on its model, so such a prediction is a broken model.
UNSTABLE = 10.0
#: the last fit is kept for a trial it explains to this many times its own residual.
REFIT = 1.1


class ModelILC(Controller):
    """A feedforward learned on the trial model of the nominal robot, plus a current PD.

    Subclasses give :meth:`step`, the change of the feedforward from a finished trial.
    """

    plants = (RigidPlant, FlexiblePlant)
    memory_fields = ("u",)  # the learned feedforward
    options: ModelILCOptions

    def reset(self, task: Task) -> None:
        """The model plant, the loop, u_1 = nominal inverse dynamics, the weights."""
        super().reset(task)
        o = self.options
        self.loop: Loop = closed_loop(task, o.kp, o.kd, o.bandwidth)
        self.loop_k: Loop = self.loop  # the loop of the last trial's G (the fitted model's)
        n = task.model.dof
        self.kp = self.loop.kp
        self.Q = np.broadcast_to(np.asarray(o.q, float), (n,)).copy()
        if self.Q.shape != (n,):
            raise ReplearnError(f"{self.name}: q needs one value or {n}; got {o.q}.")
        self.u = self.loop.u_ref.copy()
        self.u_first = self.u.copy()
        self.model_1: TrialModel = trial_model(self.loop, task.trajectory)
        kp = self.kp
        # sigma = ||G diag(kp)||_Q: the scale of the weights (docs/readings.md).
        sq = np.sqrt(self.Q)
        self.sigma = power_norm(
            lambda v: sq * self.model_1.apply(v * kp),
            lambda w: self.model_1.adjoint(sq * w) * kp,
            self.u.shape,
        )
        cutoff = default_cutoff(task.dt, o.bandwidth) if o.qfilter is None else o.qfilter
        self.qfilter = QFilter(cutoff, task.dt) if cutoff > 0 else None
        limits = task.model.limits
        self.effort = limits.effort if (o.limits and limits.has_effort) else None
        if o.limits and self.effort is None:
            raise ReplearnError(f"{self.name}: limits=true but the URDF gives no effort limits.")
        self._record = NormOptimalRecord()
        self.fit: Fit | None = None
        self._fit_refused = False  # said once per run
        self._fit_friction = True  # fits may add joint friction (until a back-off after one)
        self._prediction: np.ndarray | None = None
        # the last trial model linearised (G, states, commands), kept while it still holds
        self._linearised: tuple[TrialModel, np.ndarray, np.ndarray] | None = None
        self._riccati: tuple[TrialModel, np.ndarray, Riccati] | None = None
        # the last Gauss-Newton step's change of du relative to du, and |du| then
        self._nonlinearity: tuple[float, float] | None = None

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """The loop's feedback and the learned feedforward (clipped so the sum is in limits)."""
        fb = self.loop.feedback(i, y)
        ff = self.u[i]
        if self.effort is not None:
            ff = np.minimum(np.maximum(ff, -self.effort - fb), self.effort - fb)
        return fb, ff

    @classmethod
    def batched(cls, laws: Sequence[Controller]) -> BatchCommand:
        """Every run's loop feedback and clipped feedforward at once (stacked for the trial)."""
        return ModelILCBatch(laws)

    def table_command(self) -> TableCommand | None:
        """The loop's PD (a rigid one) and the table u_k, clipped as :meth:`command` does.

        :meth:`Loop.feedback` computes the PD in the form the compiled trial does: exact.
        """
        loop = self.loop
        n = self.task.model.dof
        if not loop.is_pd:
            return None  # flexible joints: the feedback reads the motors too
        return TableCommand(
            loop.kp, loop.kd, loop.x_ref[:, :n], loop.x_ref[:, n:], self.u,
            feedforward_limit=self.effort,
        )  # fmt: skip

    def trial_model_of(self, trial: Trial) -> TrialModel:
        """G along the finished trial (or along q_d when relinearise is off).

        With ``identify``, G is that of the model fitted to the trial
        (:func:`replearn.analysis.identify.fit_parameters`) where the fit explains its torques, else
        of the nominal model. The last trial model linearised (along the last trial, or along
        the model's prediction of this one in :meth:`NormOptimal.refine`) is kept where it is
        this trial's to :data:`~replearn.analysis.trial_model.REUSE_TOLERANCE`
        (:func:`~replearn.analysis.trial_model.reusable`).
        """
        if not self.options.relinearise:
            return self.model_1
        loop = self.loop_k = self.loop
        if self.options.identify:
            if not self._fit_holds(trial):
                self.fit = fit_parameters(
                    self.task.model, trial, self.task.plant, friction=self._fit_friction
                )
            assert self.fit is not None
            if self.fit.used:
                loop = dataclasses.replace(loop, plant=self.fit.plant(self.task.plant))
                self.loop_k = loop
            elif not self._fit_refused:
                self._fit_refused = True
                warnings.warn(
                    f"{self.name}: the model fitted to trial {trial.index} is not used "
                    f"({self.fit.why}); the update linearises the nominal model "
                    "(--gain identify=false skips the fit).",
                    ReplearnWarning,
                    stacklevel=3,
                )
        X, U = trial_states(loop.plant, trial), trial.u
        last = self._linearised
        if last is not None and reusable(last[0], loop.plant, X, U, *last[1:]):
            return last[0]
        G = linearise(loop.plant, X, U, loop.K, self.task.trajectory.dt, midpoint=self.midpoint)
        self._linearised = (G, X, U)
        return G

    def _fit_holds(self, trial: Trial) -> bool:
        """Whether the last used fit explains ``trial`` as well as its own (no refit needed).

        Its residual on the trial (:meth:`~replearn.analysis.identify.Fit.residual_on`) within
        :data:`REFIT` of the one on its own trial, or below
        :data:`~replearn.analysis.identify.EXPLAINED`.
        """
        fit = self.fit
        if fit is None or not fit.used:
            return False
        return fit.residual_on(trial, self.task.plant) <= REFIT * fit.residual + EXPLAINED

    @property
    def midpoint(self) -> bool:
        """Whether re-linearising takes each step's Jacobians at its middle (``midpoint``).

        Not with effort limits: there the command sits on its bound at many samples, and
        how many of them the robot then clips (what the supervisor watches) moves with G's
        last digits (docs/readings.md, "Cost of the update").
        """
        return self.options.midpoint and self.effort is None

    def riccati(self, G: TrialModel, W: np.ndarray) -> Riccati:
        """The Riccati recursion of G with the weight W of du, kept while G and W are the same."""
        kept = self._riccati
        if kept is not None and kept[0] is G and np.array_equal(kept[1], W):
            return kept[2]
        lq = Riccati(G, self.Q, W)
        self._riccati = (G, W.copy(), lq)
        return lq

    def learn(self, trial: Trial) -> None:
        """U_{k+1} = u_k + Q(du) - gamma (u_k - u_1), u_k what the trial applied.

        Raises:
            FloatingPointError: the step is not finite, or the trial model predicts an RMS
                error above :data:`UNSTABLE` times this trial's (a trial model that is
                unstable along the trial, as with a robot whose readings arrive late): the
                step is not one to play (the run loop's supervisor goes back to the best
                memory).
        """
        with one_blas_thread(), np.errstate(over="ignore", invalid="ignore"):
            self._learn(trial)

    def _learn(self, trial: Trial) -> None:
        try:
            self._update(trial)
        except FloatingPointError as exc:
            if not self._drop_friction():
                raise
            warnings.warn(
                f"{exc}; the step is made again on the model fitted without joint friction, "
                "and the later fits leave it out.",
                ReplearnWarning,
                stacklevel=3,
            )
            self._update(trial)  # once more, on the fit without the joint friction

    def _drop_friction(self) -> bool:
        """Leave joint friction out of the later fits where the last used fit had it (if so)."""
        if self.fit is None or not self.fit.used or self.fit.friction is None:
            return False
        self._fit_friction = False
        self.fit = None
        self._linearised = None
        return True

    def _update(self, trial: Trial) -> None:
        G = self.trial_model_of(trial)
        e = trial.measured_error[1:]
        u_k = trial.u_feedforward
        self._prediction = None
        du = self.step(G, e, u_k, trial)
        exact = self.qfilter is None and self.options.forgetting == 0
        if self.qfilter is not None:
            du = self.qfilter(du)
        du = du + forget(u_k, self.u_first, self.options.forgetting)
        self.u = u_k + du
        # the model's own prediction where a step refined it (and nothing changed it since)
        predicted = self._prediction if exact and self._prediction is not None else e + G.apply(du)
        rms_next, rms_this = float(np.sqrt(np.mean(predicted**2))), float(np.sqrt(np.mean(e**2)))
        finite = bool(np.all(np.isfinite(du))) and np.isfinite(rms_next)
        if not finite or rms_next > UNSTABLE * rms_this:
            raise FloatingPointError(
                f"{self.name}'s step after trial {trial.index} predicts an RMS error of "
                f"{rms_next:.3g} rad against this trial's {rms_this:.3g}: the trial model along "
                "the trial is unstable (the robot is not the model: delays, friction?)"
            )
        fit = None
        if self.fit is not None:
            fit = FitFigures(
                used=self.fit.used,
                residual=self.fit.residual,
                nominal_residual=self.fit.start_residual,
                friction=self.fit.friction is not None,
            )
        qp = getattr(self, "_qp", None)
        # the step that made the next trial: iterations, duality gap, commands at a bound
        figures = (
            {}
            if qp is None
            else {f"qp_{k}": qp[k] for k in ("iterations", "gap", "active") if k in qp}
        )
        self._record = NormOptimalRecord(
            figures=figures,
            predicted_rms_next=rms_next,
            rms_this=rms_this,
            model_fit=fit,
        )

    def record(self) -> NormOptimalRecord:
        """The prediction made for this trial by the last update (trial 2 on)."""
        return dataclasses.replace(self._record, figures=dict(self._record.figures))

    def step(self, G: TrialModel, e: np.ndarray, u: np.ndarray, trial: Trial) -> np.ndarray:
        """The change of the feedforward, (N, dof)."""
        raise NotImplementedError

    def learning_operator(
        self, G: TrialModel, plant: TrialModel | None = None
    ) -> tuple[Operator, Operator]:
        """T with u_{k+1} - u* = T (u_k - u*) to first order on the trial model G.

        Returns (T, T^T) as functions of an (N, dof) array. The Q-filter is taken as
        self-adjoint (filtfilt is, but for its edge padding). ``plant``: the trial model of
        the plant where it is not the law's own G (the check's band); None: G.
        """
        raise NotImplementedError

    def _wrap(self, inner: Operator, inner_t: Operator) -> tuple[Operator, Operator]:
        """(1 - gamma) I + Qf inner, and its transpose."""
        return filtered_map(self, inner, inner_t)

    def learning_map(self, task: Task) -> tuple[Operator, Operator]:
        """:meth:`learning_operator` on the nominal trial model of the first trial.

        With ``task.plant_model`` (the check's band) the plant's G is of that robot, closed
        with the law's own feedback, while the law's update keeps its nominal G.
        """
        self.reset(task)
        if task.plant_model is None:
            return self.learning_operator(self.model_1)
        plant = model_plant(task.plant_model, task.plant)
        x_ref, u_ref = desired_reference(plant, task.trajectory)
        loop = dataclasses.replace(self.loop, plant=plant, x_ref=x_ref, u_ref=u_ref)
        return self.learning_operator(self.model_1, trial_model(loop, task.trajectory))

    def frozen_terms(
        self,
        gram: FrozenTerm,
        kp: np.ndarray,
        sigma: float,
        fresh: bool,
        cross: FrozenTerm | None = None,
    ) -> tuple[FrozenTerm, FrozenTerm | None]:
        """The law's learning term and (where that keeps digits) the whole T, frozen.

        Both are transfer matrices of (i, z), built from ``gram(i, z)`` = G(z)^H Q G(z) at
        sample i, G the law's own trial model, and ``cross(i, z)`` = G(z)^H Q G_p(z), G_p
        the plant's where it differs (the check's band; None: ``gram``).
        """
        raise NotImplementedError

    def frozen_map(self, task: Task, indices: np.ndarray, fresh: bool = True) -> Frozen:
        """The law frozen at ``indices`` (docs/readings.md, replearn.runs.check).

        ``fresh``: without resetting the law (its reset linearises the whole trial and finds
        sigma = ||G kp|| by power iteration, several trials' worth on a Panda): the same
        loop, weights and filter as its reset makes, with sigma the largest frozen-time gain
        ||Q^1/2 G(e^jw) kp|| at the postures -- the lifted map's norm as the trial grows long
        (within a few % of the law's own sigma; the verdict does not hinge on it). Else the
        law's own figures, after its reset.
        """
        n, o = task.model.dof, self.options
        if fresh:
            loop = closed_loop(task.nominal, o.kp, o.kd, o.bandwidth)
            kp = loop.kp
            Q = np.broadcast_to(np.asarray(o.q, float), (n,)).copy()
            A, B = {}, {}
            for i in indices:
                Ai, Bi = step_jacobian(loop.plant, loop.x_ref[i], loop.u_ref[i], task.dt)
                A[int(i)], B[int(i)] = Ai - Bi @ loop.K, Bi
            K, qf = loop.K, make_qfilter(o.qfilter, task.dt, o.bandwidth)
        else:
            G = self.model_1
            A = {int(i): G.A[i] for i in indices}
            B = {int(i): G.B[i] for i in indices}
            kp, Q, K, qf = self.kp, self.Q, G.K, self.qfilter
        fp = None  # the plant's frozen model where the check's band gives one
        if task.plant_model is not None:
            plant = model_plant(task.plant_model, task.plant)
            x_ref, u_ref = desired_reference(plant, task.trajectory)
            Ap, Bp = {}, {}
            for i in indices:
                Ai, Bi = step_jacobian(plant, x_ref[i], u_ref[i], task.dt)
                Ap[int(i)], Bp[int(i)] = Ai - Bi @ K, Bi
            fp = Frozen(Ap, Bp, K, n, lambda i, z: z, None, 0.0, None, kp, task.dt)

        def gram(i: int, z: np.ndarray) -> np.ndarray:
            Gz = fz.response(i, z)[:, :n, :]  # |z| = 1: the factor z of G cancels in G^H G
            return np.einsum("fki,k,fkj->fij", Gz.conj(), Q, Gz)

        def cross(i: int, z: np.ndarray) -> np.ndarray:  # G^H Q G_p: the plant's G on the right
            assert fp is not None
            Gz, Gp = fz.response(i, z)[:, :n, :], fp.response(i, z)[:, :n, :]
            return np.einsum("fki,k,fkj->fij", Gz.conj(), Q, Gp)

        if fresh:
            w = np.concatenate([[0.0], np.geomspace(2 * np.pi / task.trajectory.steps, np.pi, 60)])
            z = np.exp(1j * w)
            fz = Frozen(A, B, K, n, lambda i, z: z, None, 0.0, None, kp, task.dt)
            sigma = max(
                float(np.linalg.svd(gram(i, z) * kp[None, :, None] * kp[None, None, :],
                                    compute_uv=False).max())
                for i in samples(task.trajectory.steps, POSTURES)
                if int(i) in A
            ) ** 0.5  # fmt: skip
        else:
            sigma = self.sigma
        inner, whole = self.frozen_terms(gram, kp, sigma, fresh, None if fp is None else cross)
        fz = Frozen(
            A, B, K, n, inner, None, o.forgetting, qf, kp, task.dt, selfadjoint=fp is None
        )  # fmt: skip
        fz.whole = whole
        return fz


class ModelILCBatch(BatchCommand):
    """:meth:`ModelILC.command` for B runs: K (B, dof, ns), x_ref and u (N, B, ...)."""

    def __init__(self, laws: Sequence[Controller]) -> None:
        super().__init__(laws)
        own: list[ModelILC] = list(laws)  # type: ignore[arg-type]  # laws of this class
        self.loop = own[0].loop
        self.minus_K = np.stack([-law.loop.K for law in own])
        self.kp = np.stack([law.loop.kp for law in own])  # the PD's form where loop.is_pd
        self.kd = np.stack([law.loop.kd for law in own])
        self.x_ref = stacked([law.loop.x_ref for law in own])
        self.u = stacked([law.u for law in own])
        limited = [law.effort is not None for law in own]
        self.clip = [b for b, on in enumerate(limited) if on]
        effort = [law.effort if law.effort is not None else np.zeros(law.kp.size) for law in own]
        self.effort = np.stack(effort)

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """(feedback, feedforward), (B, dof) each."""
        if self.loop.is_pd:  # Loop.feedback's PD, run by run (2.16)
            n = self.kp.shape[1]
            x = self.x_ref[i]
            fb = -self.kp * (y.q - x[:, :n]) - self.kd * (y.v - x[:, n:])
        else:
            dx = self.loop.states(y) - self.x_ref[i]
            # (-K) dx per run: the stacked matmul is the single run's -K @ dx, row by row
            fb = np.matmul(self.minus_K, dx[:, :, None])[:, :, 0]
        ff = np.array(np.broadcast_to(self.u[i], fb.shape))
        if self.clip:
            c, effort = self.clip, self.effort[self.clip]
            ff[c] = np.minimum(np.maximum(ff[c], -effort - fb[c]), effort - fb[c])
        return fb, ff


class NormOptimal(ModelILC):
    """Norm-optimal ILC, min ||e||_Q^2 + ||du||_S^2 + ||u||_R^2, on the re-linearised model."""

    name = "norm-optimal"
    summary = "norm-optimal ILC (Amann-Owens-Rogers) on the re-linearised trial model, with PD"
    source = (
        "N. Amann, D. H. Owens, E. Rogers, Iterative learning control for discrete-time "
        "systems with exponential rate of convergence, IEE Proc. Control Theory Appl. 143 "
        "(1996)"
    )
    Options = NormOptimalOptions
    options: NormOptimalOptions

    def reset(self, task: Task) -> None:
        """The weights S and R per joint from the model's scale."""
        super().reset(task)
        o = self.options
        scale = self.sigma**2 / self.kp**2
        self.S, self.R = o.s * scale, o.r * scale
        self.W = self.S + self.R

    def back_off(self, factor: float) -> bool:
        """The weight S of the change of u divided by ``factor``: smaller, surer steps.

        Where the update that made the trial worse linearised a fit with joint friction, the
        later fits leave the friction out (the rigid bodies and the armature only); so does
        an update whose step on such a fit is refused (:meth:`learn`), at once.
        """
        self.S = self.S / factor
        self.W = self.S + self.R
        self._drop_friction()
        return True

    def step(self, G: TrialModel, e: np.ndarray, u: np.ndarray, trial: Trial) -> np.ndarray:
        """The minimiser du of J (Riccati, CG, or the QP with limits)."""
        if self.effort is not None:
            fb = trial.u_feedback
            if self.options.qp == "osqp":
                du, info = qp_step(G, e, u, fb, self.Q, self.W, self.R, self.effort)
            else:
                du, info = limited_step(
                    G, e, u, fb, self.Q, self.W, self.R, self.effort,
                    iterations=self.options.qp_iterations,
                )  # fmt: skip
                if not info["converged"]:
                    warnings.warn(
                        f"effort-limited norm-optimal step: the interior point stopped after "
                        f"{info['iterations']} iterations at a duality gap of {info['gap']:.1e} "
                        "(relative); its step is within the limits but not the optimum.",
                        ReplearnWarning,
                        stacklevel=3,
                    )
            self._qp = info
            return du
        if self.options.solver == "cg":
            du, self._cg = cg_step(G, e, u, self.Q, self.W, self.R, self.options.cg_iterations)
            return du
        du = self.riccati(G, self.W).solve(e, self.R * u)
        if self.options.model_steps > 1 and self.refine_needed(du):
            du = self.refine(du, e, u)
        return du

    def refine_needed(self, du: np.ndarray) -> bool:
        """Whether :meth:`refine` would change du by more than :data:`REFINE_TOLERANCE`.

        Estimated from the last refinement: its relative change of du, scaled by |du| (the
        model's trial departs from e + G du by O(|du|^2)). No refinement yet: True.
        """
        if self._nonlinearity is None:
            return True
        change, size = self._nonlinearity
        return size == 0.0 or change * float(np.linalg.norm(du)) / size > REFINE_TOLERANCE

    def refine(self, du: np.ndarray, e: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Gauss-Newton on J with the model's own trials in place of e_k + G du.

        e_{k+1}(du) = e_k + y(u + du) - y(u), y the model's closed-loop trial (the fitted
        model where the fit is used); each step re-linearises along y(u + du) and adds the
        minimiser of J's quadratic model there (r = S du + R (u + du)).
        """
        loop, tr = self.loop_k, self.task.trajectory
        n = self.task.model.dof

        def positions(ff: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            X, U = simulate_reference(loop.plant, tr, ff, loop.K, loop.x_ref)
            return X, U, X[1:, :n]

        _, _, y_k = positions(u)
        first = du
        for _ in range(self.options.model_steps - 1):
            X, U, y = positions(u + du)
            G = linearise(loop.plant, X, U, loop.K, tr.dt, midpoint=self.midpoint)
            self._linearised = (G, X, U)  # the model's next trial: where the next G may be
            e_next = e + y - y_k
            r = self.S * du + self.R * (u + du)
            step = self.riccati(G, self.W).solve(e_next, r)
            du = du + step
            self._prediction = e_next + G.apply(step)
        size = float(np.linalg.norm(first))
        change = float(np.linalg.norm(du - first)) / size if size > 0 else 0.0
        self._nonlinearity = (change, size)
        return du

    def learning_operator(self, G: TrialModel, plant: TrialModel | None = None):
        """T = I - H^-1 (G^T Q G_p + R), H = G^T Q G + S + R (then filter and forgetting).

        G_p = ``plant`` (the check's band), else G.
        """
        Gp = G if plant is None else plant
        zero = np.zeros((G.steps, G.dof))
        lq = Riccati(G, self.Q, self.W)

        def inner(x):
            return lq.solve(Gp.apply(x), self.R * x)  # -H^-1 (G^T Q G_p x + R x)

        def inner_t(x):
            # (H^-1 (G^T Q G_p + R))^T = (G_p^T Q G + R) H^-1, and H^-1 x = -solve(0, x)
            y = -lq.solve(zero, x)
            return -(Gp.adjoint(self.Q * G.apply(y)) + self.R * y)

        return self._wrap(inner, inner_t)

    def frozen_terms(
        self,
        gram: FrozenTerm,
        kp: np.ndarray,
        sigma: float,
        fresh: bool,
        cross: FrozenTerm | None = None,
    ) -> tuple[FrozenTerm, FrozenTerm | None]:
        """-H^-1 (G^H Q G_p + R) and (G_p = G) T = H^-1 S itself, H = G^H Q G + S + R, frozen."""
        o = self.options
        n = kp.size
        scale = sigma**2 / kp**2
        S, R = o.s * scale, o.r * scale
        W = S + R

        def inner(i: int, z: np.ndarray) -> np.ndarray:
            GQG = gram(i, z)
            GQGp = GQG if cross is None else cross(i, z)
            return -np.linalg.solve(GQG + np.diag(W), GQGp + np.diag(R))

        def whole(i: int, z: np.ndarray) -> np.ndarray:  # I - H^-1 (G^H Q G + R) = H^-1 S
            return np.linalg.solve(
                gram(i, z) + np.diag(W), np.broadcast_to(np.diag(S), (z.size, n, n))
            )

        return inner, whole if cross is None else None
