"""The two-operational-modes controller of chapters 3-4, (4.11)-(4.27), and its one-mode relative.

Per trial k and sample t (all vectors per joint, gains diagonal):

- v_k = q_d' - lambda e_k (4.11), e_k = q_k - q_d
- r_k = e_k' + lambda e_k (4.12)
- S_hat_k(t) = S_hat_{k-1}(t) - K_L r_k(t) (4.27)
- u_k = S_hat_k - kp r_k - beta r_k |e_k|^2 (4.24)-(4.26), |e_k| the norm over all joints

The update (4.27) is made *within* trial k, at each sample, from the value S_hat_{k-1}(t)
stored at the same t of the previous trial: the current r_k acts at once through -K_L r_k
(the single operational mode, a feedback of total gain kp + K_L on r), and the stored profile
carries what was learned to the next trial (the repetitive operational mode). Written out,
u_k = u_{k-1} - kp (r_k - r_{k-1}) - K_L r_k - (f_k - f_{k-1}), the thesis's (4.48).

Reading of the OCR: (4.27) is printed without its time argument; the proof of Theorem 4.1
(the Lyapunov term integrated over [(k-1)T, kT] in (4.34), and (4.32)) and of Theorem 4.2
((4.47)-(4.48)) compare S_hat of consecutive trials at the same time t, which is the reading
used here. The sign of (4.27) follows from (4.37): with u = S_hat - ..., the closed loop (4.30)
has M r' + (C + kp) r = S_hat - S - f, so a positive r (the arm ahead of the motion) must
lower S_hat, hence the minus sign.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from replearn.analysis.frozen import Frozen, Operator, frozen_rigid, rigid_model
from replearn.controllers.base import (
    BatchCommand,
    Controller,
    RFeedback,
    TableCommand,
    Task,
    along_key,
    shared,
    stacked,
)
from replearn.controllers.qfilter import (
    FilterOptions,
    apply_filter,
    filtered_map,
    forget,
    forgetting_of,
    make_qfilter,
    qfilter_option,
)
from replearn.core.trial import LawRecord, Trial
from replearn.errors import ReplearnWarning
from replearn.model.gains import inertia_along, per_joint, sampled_loop_mode
from replearn.model.robot import Robot, rigid_terms
from replearn.motion.trajectory import Trajectory
from replearn.options import Gain, expand, joints, number, word
from replearn.plants.base import Measurement
from replearn.plants.constrained import ConstrainedPlant

#: where S_hat_0 comes from.
STARTS = ("model", "desired", "zero")

#: w of the default gains, rad/s (our choice). 15 rather than the PD's 10: on the Kinova the
#: wrist's gravity stiffness (sqrt(dg/dq / m) = 8 rad/s) is too close to 10 rad/s and its
#: error then falls slowly and not monotonically over ten trials; at 15 every arm we ship
#: converges monotonically (two_link_ch4/ch8, panda, ur5, kinova, z1).
DEFAULT_BANDWIDTH = 15.0

#: the reflected rotor inertia (armature) the default gains allow for on every joint, as a
#: share of the model's largest joint inertia: none by default. 0.05 learns a Panda with
#: armature 0.1 kg m^2 but makes its joint 7 unstable with a 2-sample delay
#: (docs/readings.md, "The true robot's differences").
ROTOR_SHARE = 0.0

#: |e| (rad) at which the default robust term beta r |e|^2 equals kp r (our choice).
ROBUST_ERROR_SCALE = 0.1


#: the gain margin the default gains keep in the sampled loop (our choice).
GAIN_MARGIN = 1.5


#: a joint whose share of the too-fast sampled mode is at least this is slowed (our choice).
MODE_SHARE = 0.25


def sampled_bandwidth(model: Robot, trajectory: Trajectory, m: np.ndarray, w: float) -> np.ndarray:
    """The default bandwidth per joint, rad/s: w, lowered where the sampled loop needs a margin.

    Gains scaled by diag M give a pair of coupled joints whose combined inertia is small (the
    xArm7's coaxial joints 1 and 3 when it stands upright) a mode much faster than w. With
    the command held over each sample, that mode can be unstable at 1 ms. The loop
    M e'' = -(kp + K_L)(e' + lambda e) is checked on the nominal model along the motion
    (:func:`replearn.model.gains.sampled_loop_mode`) with its gains times
    :data:`GAIN_MARGIN`; while its spectral radius is not below 1, w is lowered by 20 % on
    the joints that move in the mode (a share of at least :data:`MODE_SHARE`), and a
    ReplearnWarning says so. Only those joints: lowering every joint's w as well leaves a
    joint that gravity stiffens (the xArm7's wrist joint 6) learning slowly. On the arms we
    tried (thesis arms, Panda, UR5/10, Kinova, Z1, Talos arm, SO-101) w = 15 rad/s passes as
    it is; the xArm7 gets 7.68 rad/s on joints 1 and 3.
    """
    rows = np.linspace(0, len(trajectory.q) - 1, 50).round().astype(int)
    M = np.array([model.mass_matrix(trajectory.q[i]) for i in rows])
    dt = trajectory.dt

    def lowered() -> np.ndarray:
        chosen = np.full(m.shape, float(w))
        while chosen.min() > 1.0:
            kv = 2 * chosen * m
            radius, share = sampled_loop_mode(
                M, GAIN_MARGIN * kv * chosen / 2, GAIN_MARGIN * kv, None, dt, samples=len(rows)
            )
            if radius < 1.0:
                break
            chosen = np.where(share >= MODE_SHARE, 0.8 * chosen, chosen)
        return chosen

    # the same loop for runs with the same inertias along the motion: computed once
    chosen = shared(("two-mode bandwidth", along_key(None, M, m, np.array([w, dt]))), lowered)
    if np.any(chosen < w):
        slowed = ", ".join(str(j + 1) for j in np.flatnonzero(chosen < w))
        warnings.warn(
            f"two-mode: default bandwidth lowered from {w:g} to {chosen.min():.3g} rad/s on "
            f"joint(s) {slowed} so that the sampled loop on {model.name} keeps a gain margin of "
            f"{GAIN_MARGIN:g} at dt = {trajectory.dt:g} s; give kp, kl and lam to override.",
            ReplearnWarning,
            stacklevel=3,
        )
    return chosen


@dataclass(frozen=True)
class TwoModeOptions(FilterOptions):
    """The gains of (4.11)-(4.27), S_hat_0, the memory's Q-filter and forgetting.

    The Q-filter is on by default (without it the error grows again after ~150 trials:
    docs/readings.md, "All day: defaults that hold"); ``qfilter=0`` is (4.27) as printed.
    """

    owner = "controller 'two-mode'"

    qfilter: float | None = qfilter_option(on=True)

    kp: Gain | None = joints(
        None, unit="N m s/rad", help="feedback gain on r", equation="(4.24)",
        auto="bandwidth m_i",
    )  # fmt: skip
    kl: Gain | None = joints(
        None, unit="N m s/rad", help="learning gain K_L; it also acts as feedback within the "
        "trial", equation="(4.27)", auto="bandwidth m_i",
    )  # fmt: skip
    lam: Gain | None = joints(
        None, unit="1/s", help="lambda of v = q_d' - lambda e and r = e' + lambda e",
        equation="(4.11)", auto="bandwidth / 2",
    )  # fmt: skip
    beta: Gain | None = joints(
        None, unit="N m s/rad^3", help="gain of the robust term f = beta r |e|^2; 0 switches "
        "it off", equation="(4.25)", low=0.0, low_open=False, auto="kp / (0.1 rad)^2",
    )  # fmt: skip
    bandwidth: float = number(
        DEFAULT_BANDWIDTH, unit="rad/s", help="w of the default gains (lowered if the sampled "
        "loop needs it)", low=0.0, low_open=True,
    )  # fmt: skip
    rotor: float = number(
        ROTOR_SHARE, help="reflected rotor inertia the default gains allow for on every joint, "
        "as a share of the model's largest joint inertia (0: the links' inertia only)",
        low=0.0, low_open=False,
    )  # fmt: skip
    start: str = word(
        "model",
        STARTS,
        help="S_hat_0: the nominal model's estimate at the measured state, the same along "
        "the desired motion, or zero",
        equation="(4.26)",
    )


@dataclass(frozen=True)
class TwoModeSingleOptions(TwoModeOptions):
    """The same options as the two-mode law's."""

    owner = "controller 'two-mode-single'"


@dataclass
class TwoModeRecord(LawRecord):
    """What the two-mode law records of a trial.

    Attributes:
        S_hat: S_hat_k over the trial, (N, dof), N m: the feedforward the next trial starts
            from (4.26) before any Q-filter or forgetting.
    """

    S_hat: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


class TwoMode(Controller):
    """u_k = S_hat_k - kp r_k - beta r_k |e_k|^2, S_hat_k(t) = S_hat_{k-1}(t) - K_L r_k(t).

    The thesis's controller (4.24)-(4.27), converging within a trial (Theorem 4.1) and across
    trials (Theorem 4.2). The feedforward part of the command is the memory S_hat_{k-1}(t)
    (S_hat_0 in the first trial); the feedback part is -(kp + K_L) r - beta r |e|^2.

    Default gains (our choice; the thesis gives none): with w_i = ``bandwidth`` (lowered on
    the joints of a sampled mode that needs it, :func:`sampled_bandwidth`) and m_i the
    largest inertia joint i sees in the model along the motion (:func:`inertia_along`) plus
    ``rotor`` times the largest m_j (a rotor inertia the URDF does not give),
    kp_i = K_L,i = w_i m_i and lambda_i = w_i / 2. The feedback on r then has gain 2 w m_i, i.e.
    the PD of :func:`replearn.model.gains.default_pd` (w^2 m_i, 2 w m_i) with a critically damped
    double pole at -w; each trial keeps kp / (kp + K_L) = 1/2 of the slowly varying
    feedforward error.
    beta_i = kp_i / (0.1 rad)^2: the robust term equals kp r when |e| = 0.1 rad and
    vanishes as the error does.

    The memory sums -K_L r over the trials with no forgetting, as (4.27) does: sensor noise
    in r is summed into it too. With the ch. 8 noise (``--noise``) the error stops falling
    after a few trials (and grows slowly on the Panda); the thesis studies ch. 4 without noise.

    Options (:class:`TwoModeOptions`): kp, kl, lam, beta, bandwidth, and ``start``, S_hat_0,
    what the first trial uses in place of a previous trial: 'model': the nominal model's
    estimate (4.26) M~(q) v' + C~(q, q') v + g~(q) at the measured state, as in (4.24);
    'desired': the same along the desired motion (the nominal inverse dynamics, a pure
    feedforward); 'zero': nothing.
    """

    name = "two-mode"
    summary = (
        "two operational modes: u = S_hat - kp r - beta r|e|^2, "
        "S_hat_k(t) = S_hat_{k-1}(t) - K_L r_k(t) (4.11)-(4.27)"
    )

    #: on a constraint, the thesis's ch. 5 law does this law's job (motion and force).
    variants = {ConstrainedPlant: "constrained"}
    equations = expand("(4.11)-(4.27)")
    Options = TwoModeOptions
    memory_fields = ("memory",)  # the class names S_hat_{k-1}; the instance holds it
    options: TwoModeOptions

    #: whether the memory is carried to the next trial (False: single operational mode).
    learns_across_trials = True

    def reset(self, task: Task) -> None:
        """Resolve the gains against the model and set S_hat_0."""
        super().reset(task)
        tr, model = task.trajectory, task.model
        n = model.dof
        o = self.options
        links = inertia_along(model, tr.q)
        m = links + o.rotor * float(links.max())  # the inertia the gains are scaled to
        w = np.full(n, o.bandwidth)
        if o.kp is None and o.kl is None and o.lam is None:
            w = sampled_bandwidth(model, tr, m, o.bandwidth)
        self.joint_bandwidth = w  # rad/s per joint
        self.bandwidth_used = float(w.min())  # the Q-filter's
        self.kp = w * m if o.kp is None else per_joint(o.kp, n, "kp")
        self.kl = w * m if o.kl is None else per_joint(o.kl, n, "kl")
        self.lam = w / 2 if o.lam is None else per_joint(o.lam, n, "lam")
        self.beta = (
            self.kp / ROBUST_ERROR_SCALE**2
            if o.beta is None
            else per_joint(o.beta, n, "beta", allow_zero=True)
        )
        self._gain = self.kp + self.kl  # the feedback on r within the trial
        self._q, self._v, self._a = tr.q, tr.v, tr.a
        # S_hat_{k-1}(t_i): None where it is computed from the measurement (S_hat_0 'model').
        self.memory: np.ndarray | None = None
        if o.start == "zero":
            self.memory = np.zeros((tr.steps, n))
        elif o.start == "desired":
            self.memory = np.array(
                [model.inverse_dynamics(tr.q[i], tr.v[i], tr.a[i]) for i in range(tr.steps)]
            )
        self._used = np.zeros((tr.steps, n))  # S_hat_{k-1}(t_i) as applied in trial k
        self._current = np.zeros((tr.steps, n))  # S_hat_k(t_i)
        self.qfilter = make_qfilter(o.qfilter, tr.dt, self.bandwidth_used)
        self._first: np.ndarray | None = None  # S_hat_0 as the first trial used it

    def start_trial(self, index: int) -> None:
        """Trial ``index`` fills S_hat_index from S_hat_{index - 1}.

        Where S_hat_{index - 1} is a table (not the model estimate at the measured state), it
        is what every sample will apply, so it is copied at once (a compiled trial does not
        call :meth:`command`).
        """
        self._used = np.zeros_like(self._used) if self.memory is None else self.memory.copy()
        self._current = np.zeros_like(self._current)

    def table_command(self) -> TableCommand | None:
        """Once S_hat_{k-1} is a table: -(kp + K_L) r - beta r |e|^2 plus S_hat_{k-1}(t_i).

        The trial writes S_hat_k(t_i) = S_hat_{k-1}(t_i) - K_L r (4.27) into this trial's
        store, as :meth:`command` does. None while S_hat_0 is the model estimate at the
        measured state (the first trial with ``start`` 'model', every trial of two-mode-single).
        """
        if self.memory is None:
            return None
        r = RFeedback(self.lam, self._gain, self.beta, self.kl, self._current)
        return TableCommand(
            self._gain * self.lam, self._gain, self._q, self._v, self.memory, r_feedback=r
        )

    def model_estimate(self, q: np.ndarray, qdot: np.ndarray, i: int) -> np.ndarray:
        """(4.26) S = M~(q) v' + C~(q, q') v + g~(q) on the nominal model at sample i, N m."""
        model = self.task.model
        e, de = q - self._q[i], qdot - self._v[i]
        v = self._v[i] - self.lam * e  # (4.11)
        dv = self._a[i] - self.lam * de
        return model.mass_matrix(q) @ dv + model.coriolis_matrix(q, qdot) @ v + model.gravity(q)

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """Feedback -(kp + K_L) r - beta r |e|^2 and feedforward S_hat_{k-1}(t_i)."""
        e = y.q - self._q[i]
        r = (y.v - self._v[i]) + self.lam * e  # (4.12)
        previous = self.model_estimate(y.q, y.v, i) if self.memory is None else self.memory[i]
        self._used[i] = previous
        self._current[i] = previous - self.kl * r  # (4.27), within the trial
        feedback = -self._gain * r - self.beta * r * float(e @ e)  # -K_L r - kp r - f (4.25)
        return feedback, previous

    @classmethod
    def batched(cls, laws: Sequence[Controller]) -> BatchCommand:
        """Every run's (4.12), (4.24)-(4.27) at once; S_hat_0 'model' per run (4.26)."""
        return TwoModeBatch(laws)

    def learn(self, trial: Trial) -> None:
        """Keep S_hat_k for the next trial (the repetitive operational mode).

        With a Q-filter Q (on by default) and forgetting gamma (off by default): S_hat_k =
        S_hat_{k-1} + Q(-K_L r_k) - gamma (S_hat_{k-1} - S_hat_0), the trial's learning step
        filtered; with both off, (4.27) as printed.
        """
        if not self.learns_across_trials:
            return
        if self.qfilter is None and not self.options.forgetting:
            self.memory = self._current.copy()
            return
        if self._first is None:
            self._first = self._used.copy()
        step = apply_filter(self.qfilter, self._current - self._used)
        self.memory = self._used + step + forget(self._used, self._first, self.options.forgetting)

    def back_off(self, factor: float) -> bool:
        """K_L of the update (4.27) times ``factor``; kp takes the rest of it.

        The feedback on r within the trial, kp + K_L, is unchanged (the trial's own loop keeps
        its damping); the memory learns ``factor`` times as much per trial.
        """
        if not self.learns_across_trials:
            return False
        self.kp = self.kp + (1.0 - factor) * self.kl
        self.kl = factor * self.kl
        return True

    def _linear_loop(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(kp_e, kd_e, D): the trial's loop as a PD on (e, e') and the update as D times it.

        Linearised at e = 0 (where the robust term beta r |e|^2 vanishes), the feedback is
        -(kp + K_L) r = -(kp + K_L) lambda e - (kp + K_L) e' (4.12), (4.24), and the learning
        step -K_L r of (4.27) is D = K_L / (kp + K_L) times that feedback, joint by joint.
        """
        gain = self.kp + self.kl
        return gain * self.lam, gain, self.kl / gain

    def learning_map(self, task: Task) -> tuple[Operator, Operator]:
        """T = (1 - gamma) I + Q D F of (4.27), F the loop's change of feedback per S_hat change.

        The linear part of the law: S_hat_k = S_hat_{k-1} + Q(-K_L r_k) with
        -K_L r_k = D u_fb,k (:meth:`_linear_loop`), u_fb,k = F (S_hat_{k-1} - S*) on the
        nominal trial model of the loop -(kp + K_L) r.
        """
        self.reset(task)
        if not self.learns_across_trials:
            return super().learning_map(task)
        kp_e, kd_e, D = self._linear_loop()
        G = rigid_model(task, kp_e, kd_e)
        return filtered_map(
            self,
            lambda x: D * G.feedback_change(x),
            lambda x: G.feedback_adjoint(D * x),
        )

    def frozen_map(self, task: Task, indices: np.ndarray, fresh: bool = True) -> Frozen:
        """(4.27) frozen at ``indices``: -D K (zI - A_i)^-1 B_i, a zero diagonal block."""
        if fresh:
            self.reset(task)
        if not self.learns_across_trials:
            return super().frozen_map(task, indices, fresh=False)
        n = task.model.dof
        kp_e, kd_e, D = self._linear_loop()
        A, B, K = frozen_rigid(task, kp_e, kd_e, indices)

        def inner(i: int, z: np.ndarray) -> np.ndarray:
            return -D[None, :, None] * np.einsum("ks,fsj->fkj", K, fz.response(i, z))

        def diagonal(i: int) -> np.ndarray:
            return np.zeros((n, n))  # the feedback of sample i does not see S_hat(t_i)

        fz = Frozen(
            A, B, K, n, inner, diagonal, forgetting_of(self), self.qfilter, kp_e, task.dt
        )  # fmt: skip
        return fz

    def record(self) -> TwoModeRecord:
        """S_hat_k over the trial (N m), and the RMS of the learning step K_L r_k."""
        step = self._current - self._used
        return TwoModeRecord(
            figures={"rms_learning_step": float(np.sqrt(np.mean(step**2)))},
            S_hat=self._current.copy(),
        )


class TwoModeBatch(BatchCommand):
    """:meth:`TwoMode.command` for B runs: gains (B, dof), S_hat_{k-1} (N, B, dof).

    Each law's S_hat_{k-1}(t_i) as applied and S_hat_k(t_i) (``_used``, ``_current``) become
    rows of one (B, N, dof) array each, written at every sample as the law writes its own.
    S_hat_0 from the model estimate (4.26) at the measured state: each run's nominal M~, C~
    and g~ from its own model (Pinocchio per run), the rest of :meth:`TwoMode.model_estimate`
    over the runs at once (its products by a stacked matmul, per row the single run's).
    """

    def __init__(self, laws: Sequence[Controller]) -> None:
        super().__init__(laws)
        own: list[TwoMode] = list(laws)  # type: ignore[arg-type]  # laws of this class
        self.own = own
        B, (N, n) = len(own), own[0]._used.shape
        self.used, self.current = np.zeros((B, N, n)), np.zeros((B, N, n))
        for b, law in enumerate(own):  # what start_trial zeroed, as views of the batch's
            law._used, law._current = self.used[b], self.current[b]
        self.q, self.v = stacked([law._q for law in own]), stacked([law._v for law in own])
        self.lam = np.stack([law.lam for law in own])
        self.kl = np.stack([law.kl for law in own])
        self.gain = np.stack([law._gain for law in own])
        self.beta = np.stack([law.beta for law in own])
        self.estimated = [b for b, law in enumerate(own) if law.memory is None]
        memories = [np.zeros((N, n)) if law.memory is None else law.memory for law in own]
        self.memory = stacked(memories)
        E = self.estimated
        self.models = [own[b].task.model for b in E]  # S_hat_0 'model' (4.26), these runs
        if E:
            a = stacked([law._a for law in own])
            self.q_e, self.v_e, self.a_e = (t if t.shape[1] == 1 else t[:, E] for t in (
                self.q, self.v, a))  # fmt: skip
            self.lam_e = self.lam[E]

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """Feedback -(kp + K_L) r - beta r |e|^2 and feedforward S_hat_{k-1}(t_i), (B, dof)."""
        e = y.q - self.q[i]
        r = (y.v - self.v[i]) + self.lam * e  # (4.12)
        previous = np.empty_like(r)
        previous[...] = self.memory[i]  # S_hat_{k-1}(t_i), shared or per run
        if self.estimated:
            previous[self.estimated] = self.model_estimate(i, y)  # (4.26)
        self.used[:, i] = previous
        self.current[:, i] = previous - self.kl * r  # (4.27), within the trial
        # |e|^2 per run as the single run's e @ e (the same BLAS dot, row by row)
        feedback = -self.gain * r - self.beta * r * np.vecdot(e, e)[:, None]  # (4.25)
        return feedback, previous

    def model_estimate(self, i: int, y: Measurement) -> np.ndarray:
        """:meth:`TwoMode.model_estimate` of the runs that start from the model, (E, dof), N m."""
        E = self.estimated
        q, qdot = y.q[E], y.v[E]
        M, C, g = rigid_terms(self.models, q, qdot)  # Pinocchio per run
        e, de = q - self.q_e[i], qdot - self.v_e[i]
        v = self.v_e[i] - self.lam_e * e  # (4.11)
        dv = self.a_e[i] - self.lam_e * de
        return np.matmul(M, dv[:, :, None])[:, :, 0] + np.matmul(C, v[:, :, None])[:, :, 0] + g


class TwoModeSingle(TwoMode):
    """The same law in the single operational mode only: no memory across trials.

    Every trial starts again from S_hat_0 (the nominal model, as :class:`TwoMode`'s
    ``start``), with the same feedback -(kp + K_L) r - beta r |e|^2, so without noise every
    trial is the two-mode controller's first one. This is what an adaptive-type controller
    restarted each trial does: the error of one trial is repeated in the next (ch. 3).
    """

    name = "two-mode-single"
    summary = "the two-mode law without memory across trials (single operational mode, ch. 3-4)"
    #: no ch. 5 variant: on a constraint it runs over the projection, memoryless.
    variants = {}
    Options = TwoModeSingleOptions
    options: TwoModeSingleOptions
    learns_across_trials = False
