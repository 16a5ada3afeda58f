"""Motion and force on a holonomic constraint, with parameters learned across trials (5.29)-(5.38).

Readings of the thesis, our choices and what was measured: ``docs/readings.md``
(replearn.controllers.constrained).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.core.trial import LawRecord, Trial
from replearn.errors import ReplearnError
from replearn.model.constraints import ON_SURFACE, Constraint
from replearn.model.gains import per_joint
from replearn.model.reduced_form import ReducedForm
from replearn.options import Gain, Options, expand, joints, number
from replearn.plants.base import Measurement
from replearn.plants.constrained import ConstrainedPlant

#: the default K_L keeps the learning feedback's fastest mode below this / dt (our choice:
#: a first-order mode under a sample-and-hold is lost beyond 2 / dt).
MAX_MODE_DT = 0.5


@dataclass(frozen=True)
class ConstrainedOptions(Options):
    """The gains of (5.29)-(5.37); the defaults are ours (see :class:`ConstrainedLearning`)."""

    owner = "controller 'constrained'"

    kd: Gain | None = joints(
        None, unit="N m s/rad", help="K_D (the thesis's \"kp\")", equation="(5.33)",
        auto="2 bandwidth a_j free; force_bandwidth (1 + lambda2 a_j) / lambda2 constrained",
    )  # fmt: skip
    lambda1: Gain | None = joints(
        None, unit="1/s", help="Lambda_1 of v = x_d' - Lambda_1 e_m", equation="(5.31)",
        auto="bandwidth / 2",
    )  # fmt: skip
    lambda2: Gain | None = joints(
        None, unit="1/(kg m^2)", help="Lambda_2 of z = v + Lambda_2 e_f", equation="(5.32)",
        auto="force_gain / a_j",
    )  # fmt: skip
    kl: Gain | None = joints(
        None, unit="", help="K_L, one value or one per parameter (model.parameters)",
        equation="(5.37)", low=0.0, low_open=False,
        auto="learning K_D,j / mean sum_p Y_jp^2, capped at 0.5 / dt",
    )  # fmt: skip
    bandwidth: float = number(10.0, unit="rad/s", help="w of the defaults", low=0.0, low_open=True)
    force_gain: float = number(
        0.5, unit="1", help="Lambda_2 a_j of the default Lambda_2: the gain of the one-sample "
        "force loop, in (0, 1) for the sampled force loop to settle", equation="(5.32)",
        low=0.0, high=1.0, low_open=True, high_open=True,
    )  # fmt: skip
    learning: float = number(
        2.0, unit="1", help="size of the default K_L relative to K_D; 0 learns nothing",
        equation="(5.37)", low=0.0,
    )  # fmt: skip
    force_learning: float = number(
        0.5, unit="1", help="beta_f of the force memory m_{k+1}(t) = m_k(t) + beta_f "
        "(lambda_d - lambda)(t + dt), our addition; 0 is the thesis's law", low=0.0,
        high=2.0, high_open=True,
    )  # fmt: skip
    force_bandwidth: float | None = number(
        None, unit="rad/s", help="rate of the force loop", low=0.0, low_open=True,
        auto="2 bandwidth",
    )  # fmt: skip


@dataclass
class ConstrainedRecord(LawRecord):
    """What the constrained law records of a trial.

    Attributes:
        theta_hat: the parameter estimates over the trial, thinned to about 100 rows.
    """

    theta_hat: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


class ConstrainedLearning(Controller):
    """Reduced-form motion and force control with parameter learning, (5.29)-(5.38).

    The feedforward part of the command is T^-T Y theta_hat_{k-1}(t) - J^T lambda_d (the
    memory and the desired force); the feedback part is T^-T (-Y K_L Y^T r - K_D r).

    Options (:class:`ConstrainedOptions`), their defaults ours:
        kd: K_D per joint (the thesis's "kp"), N m s/rad. Default 2 w a_j on a free joint,
            with a_j its mean effective inertia in the model along the motion
            (:meth:`_along_motion`): r then settles at about 2 w. On a constrained joint,
            where r = -Lambda_2 e_f, K_D sets the force loop: its default makes
            K_D Lambda_2 / (1 + Lambda_2 a_j) = ``force_bandwidth``.
        lambda1: Lambda_1 per joint, 1/s. Default w / 2: with the default K_D the motion
            error has the PD (w^2 a, 2 w a), critically damped (our choice).
        lambda2: Lambda_2 per joint, 1/(kg m^2) (r in rad/s per N m s of e_f). Default
            ``force_gain`` / a_j.
        kl: K_L, one value or one per parameter (``model.parameters``). Default, per body b
            carried by joint j: ``learning`` K_D,j / mean_t sum_p Y_jp^2 over its 10
            parameters p along the motion, so that the learning feedback Y K_L Y^T of
            joint j's own body is ``learning`` times K_D,j on any robot (our choice; a single
            K_L for all parameters over-drives the light wrist joints of a 7-dof arm),
            scaled down if need be so that the learning feedback's fastest mode on the free
            joints stays below 0.5 / dt.
        bandwidth: w of the defaults, rad/s.
        force_gain: Lambda_2 a_j of the default Lambda_2, in (0, 1): the gain of the
            one-sample force loop (docs/readings.md); 0.5 is our choice.
        learning: the size of the default K_L relative to K_D; 0 learns nothing.
        force_bandwidth: rate of the force loop, rad/s; default 2 w, the rate at which r
            settles on the free joints (our choice).
    """

    name = "constrained"
    # the parameter table theta(t) and the force memory m(t) of the last trial
    memory_fields = ("memory", "force_memory")
    summary = (
        "motion and force on a constraint, McClamroch-Wang reduced form, parameters "
        "learned across trials (5.29)-(5.38)"
    )
    plants = (ConstrainedPlant,)
    plant_reason = "its reduced form (5.8)-(5.26) is built on a constraint phi(q) = 0"

    equations = expand("(5.29)-(5.38)")
    Options = ConstrainedOptions
    options: ConstrainedOptions

    # -- before the first trial ------------------------------------------------------------
    def reset(self, task: Task) -> None:
        """Build the reduced form along the motion, resolve the gains, theta_hat_0 = model's."""
        super().reset(task)
        constraint = task.plant_spec(Constraint, self.name, "--constraint")  # type: ignore[type-abstract]
        model, tr = task.model, task.trajectory
        self.constraint = constraint.with_robot(model)
        off = max(
            float(np.max(np.abs(self.constraint.phi(q)))) for q in tr.q[:: max(1, tr.steps // 50)]
        )
        if off > ON_SURFACE:
            raise ReplearnError(
                f"the desired motion leaves the constraint (|phi| up to {off:.3g}); give a "
                "motion on the surface (replearn.plants.constrained.trajectory_along)."
            )
        self.rf = ReducedForm(self.constraint, tr.q[:: max(1, tr.steps // 20)])
        n, m, N = model.dof, self.constraint.m, tr.steps
        f, c = self.rf.free, self.rf.constrained
        # On the surface x_d,1 = x_d,1' = x_d,1'' = 0 and x_d,2 = q_d,2 (5.10), (5.23).
        self.xd = np.zeros((N + 1, n))
        self.xd_dot = np.zeros((N + 1, n))
        self.xd_ddot = np.zeros((N + 1, n))
        self.xd[:, f], self.xd_dot[:, f], self.xd_ddot[:, f] = tr.q[:, f], tr.v[:, f], tr.a[:, f]
        if task.force is None:
            self.force_desired = np.zeros((N + 1, m))
        else:
            self.force_desired = np.asarray(task.force, float)
            if self.force_desired.shape != (N + 1, m):
                raise ReplearnError(
                    f"the desired force must be (steps + 1, m) = ({N + 1}, {m}); got "
                    f"{self.force_desired.shape}."
                )
        a, own = self._along_motion()
        o = self.options
        w = o.bandwidth
        force_bandwidth = 2 * w if o.force_bandwidth is None else o.force_bandwidth
        if o.kd is None:
            # On a constrained joint r = -Lambda_2 e_f: K_D sets the force loop's rate,
            # K_D Lambda_2 / (1 + Lambda_2 a) = force_bandwidth there (our choice).
            self.kd = 2 * w * a
            l2 = o.force_gain / a if o.lambda2 is None else per_joint(o.lambda2, n, "lambda2")
            self.kd[c] = force_bandwidth * (1 + l2[c] * a[c]) / l2[c]
        else:
            self.kd = per_joint(o.kd, n, "kd")
        self.lambda1 = (
            np.full(n, w / 2) if o.lambda1 is None else per_joint(o.lambda1, n, "lambda1")
        )
        self.lambda2 = o.force_gain / a if o.lambda2 is None else per_joint(o.lambda2, n, "lambda2")
        p = model.parameters.size
        if o.kl is None:
            # Per body b: its own joint's learning feedback sum_p K_L,p Y_bp^2 = learning K_D,b.
            own = np.maximum(own, 1e-2 * float(np.max(own)))
            self.kl = np.repeat(o.learning * self.kd[self._body_joint] / own, 10)
            # The learning feedback Y K_L Y^T r acts within the sample-and-hold loop: its
            # fastest mode on the free joints, max eig A_ff^-1 (Y K_L Y^T)_ff along the
            # motion, is kept below MAX_MODE_DT / dt (our choice).
            fastest = self._fastest_learning_mode()
            if fastest * task.dt > MAX_MODE_DT:
                self.kl *= MAX_MODE_DT / (fastest * task.dt)
        else:
            self.kl = per_joint(o.kl, p, "kl", allow_zero=True)
        self.force_memory = np.zeros((N, m))
        self.rate = 1.0  # the share of each trial's change that is kept (back_off lowers it)
        self.theta0 = model.parameters.copy()
        self.memory = np.tile(self.theta0, (N, 1))

    def _along_motion(self, samples: int = 21) -> tuple[np.ndarray, np.ndarray]:
        """Mean effective inertia per joint, and per body the mean of its own joint's sum Y^2.

        Along the desired motion. The effective inertia of joint j is 1 / (A^-1)_jj: the
        inertia it moves when the other joints are free, over the free block A_ff of A for a
        free joint (the others on the surface move with it) and over the whole A for a
        constrained one (the force loop's gain, ``force_gain``, is Lambda_2 times it). Gains
        scaled by it (rather than by diag A) keep every mode of A^-1 K_D within n times the
        intended rate: a wrist near its singular posture (the xArm7's reference) has two
        joints whose difference moves almost no inertia. For body b, carried by joint j(b):
        sum_p Y_{j(b) p}^2 over its 10 parameters p.
        """
        model, tr = self.task.model, self.task.trajectory
        # Body b (model.inertias[b + 1]) is carried by joint b + 1 of Pinocchio, whose
        # coordinate is idx_v (one per joint: replearn robots are chains of 1-dof joints).
        self._body_joint = np.array([j.idx_v for j in model.model.joints[1:]], dtype=int)
        rows = np.linspace(0, tr.steps, min(samples, tr.steps + 1)).round().astype(int)
        f, c = self.rf.free, self.rf.constrained
        inertia, own = [], []
        self._samples: list[tuple[np.ndarray, np.ndarray]] = []
        for i in rows:
            st = self.rf.to_reduced(tr.q[i], tr.v[i])
            A, _, _ = self.rf.dynamics(model, st)
            a = np.empty(model.dof)
            a[f] = 1.0 / np.diag(np.linalg.inv(A[np.ix_(f, f)]))
            a[c] = 1.0 / np.diag(np.linalg.inv(A))[c]
            inertia.append(a)
            Y = self.rf.regressor(model, st, self.xd_ddot[i], self.xd_dot[i])
            self._samples.append((A, Y))
            blocks = (Y * Y).reshape(model.dof, -1, 10).sum(axis=2)  # (joint, body)
            own.append(blocks[self._body_joint, np.arange(blocks.shape[1])])
        return np.mean(inertia, axis=0), np.maximum(np.mean(own, axis=0), 1e-12)

    def _fastest_learning_mode(self) -> float:
        """max over the motion of |eig A_ff^-1 (Y K_L Y^T)_ff|, 1/s."""
        f = np.ix_(self.rf.free, self.rf.free)
        return max(
            float(np.abs(np.linalg.eigvals(np.linalg.solve(A[f], ((Y * self.kl) @ Y.T)[f]))).max())
            for A, Y in self._samples
        )

    # -- one trial -------------------------------------------------------------------------
    def start_trial(self, index: int) -> None:
        """e_f(0) = 0; room for this trial's estimates."""
        n = self.task.model.dof
        self.e_f = np.zeros(n)
        self.theta = self.memory.copy()
        N = self.task.trajectory.steps
        self._em = np.empty((N, n))
        self._em_dot = np.empty((N, n))
        self._phi = np.zeros(N)

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """(5.29)-(5.37) at sample i; see docs/readings.md."""
        if y.force is None:
            raise ReplearnError(
                "controller 'constrained' needs the contact force measured; run it on a "
                "constrained plant."
            )
        model, rf = self.task.model, self.rf
        st = rf.to_reduced(y.q, y.v)
        lam_d = self.force_desired[i]
        e_m = st.x - self.xd[i]
        e_m_dot = st.xdot - self.xd_dot[i]
        # The force read at t_0 answers no command of this trial (the plant holds u = 0
        # before the first one): it is not fed back, and the metrics skip it (record()).
        e_f_dot = st.T.T @ (st.J.T @ (y.force - lam_d)) if i > 0 else np.zeros(model.dof)
        v = self.xd_dot[i] - self.lambda1 * e_m
        z = v + self.lambda2 * self.e_f
        z_dot = self.xd_ddot[i] - self.lambda1 * e_m_dot + self.lambda2 * e_f_dot
        r = st.xdot - z
        Y = rf.regressor(model, st, z_dot, z)
        theta_prev = self.memory[i]
        step = -self.kl * (Y.T @ r)
        self.theta[i] = theta_prev + step
        f_d = st.J.T @ (lam_d + self.force_memory[i])
        u_ff = rf.torque(st, Y @ theta_prev) - f_d
        u_fb = rf.torque(st, Y @ step - self.kd * r)
        self.e_f = self.e_f + self.task.dt * e_f_dot
        self._em[i], self._em_dot[i] = e_m, e_m_dot
        self._phi[i] = float(np.max(np.abs(self.constraint.phi(y.q))))
        return u_fb, u_ff

    def learn(self, trial: Trial) -> None:
        """Keep this trial's theta_hat_k(t) for the next (5.37), and the force memory.

        The force read at t_{i+1} answers the command held from t_i: the force memory at t_i
        learns from the force error one sample later (our addition, ``force_learning``). It
        is what (5.37) cannot learn at the start of the motion, where r = 0: the force error
        of the first samples, the same in every trial, answers the model's error along J^T.
        """
        if self.rate == 1.0:
            self.memory = self.theta.copy()
        else:
            self.memory = self.memory + self.rate * (self.theta - self.memory)
        if trial.force is not None and self.options.force_learning:
            error = self.force_desired[1:] - trial.force[1:, : self.force_desired.shape[1]]
            beta_f = self.options.force_learning * self.rate
            self.force_memory = self.force_memory + beta_f * error

    def back_off(self, factor: float) -> bool:
        """Keep ``factor`` times as much of each later trial's change: theta_hat and beta_f.

        The memory of theta_hat becomes theta_hat_{k-1} + rate (theta_hat_k - theta_hat_{k-1})
        (5.37), the force memory's gain rate beta_f; the change -K_L Y^T r still acts within
        the trial whole (its feedback, and so the trial's own loop, are unchanged).
        """
        self.rate *= factor
        return True

    def record(self) -> ConstrainedRecord:
        """Errors along the surface (free coordinates) and the constraint violation.

        summary: rms_surface_error (rad), rms_surface_velocity_error (rad/s), RMS over the
        samples and the free joints of e_m and e_m' as measured; max_abs_phi (|phi| at the
        measured postures, m for a surface); parameter_change (|theta_hat_k - theta_hat_0|
        RMS over the trial).
        """
        f = self.rf.free
        change = np.sqrt(np.mean(np.sum((self.theta - self.theta0) ** 2, axis=1)))
        mask = np.ones(self.task.trajectory.steps + 1, bool)
        mask[0] = False
        return ConstrainedRecord(
            figures={
                "rms_surface_error": float(np.sqrt(np.mean(self._em[:, f] ** 2))),
                "rms_surface_velocity_error": float(np.sqrt(np.mean(self._em_dot[:, f] ** 2))),
                "max_abs_phi": float(np.max(self._phi)),
                "parameter_change": float(change),
            },
            force_mask=mask,
            theta_hat=self.theta[:: max(1, len(self.theta) // 100)].copy(),
        )
