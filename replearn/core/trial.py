"""One trial's time series (arrays indexed by time step), what its law recorded, its figures."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from replearn.motion.reference import Reference
from replearn.motion.trajectory import Trajectory


@dataclass
class LawRecord:
    """What a law records of one trial (:meth:`replearn.controllers.base.Controller.record`).

    A law with more to keep (a series over the trial: two-mode's S_hat, the flexible law's
    estimates) records a subclass of its own with typed fields.

    Attributes:
        figures: the law's own figures of the trial by name (scalars or short lists: two-mode's
            ``rms_learning_step``, sadegh's ``projected_samples``); free-form, each law its
            own; they go into the trial's entry of the JSON (:class:`TrialSummary`).
        force_mask: the samples, (N + 1,) bool, over which the force figures are taken (a
            wall is touched part-time; the force at t_0 comes before any command); None for all.
        adapter: the part of the adapter the law ran inside, or None.
    """

    figures: dict[str, Any] = field(default_factory=dict)
    force_mask: np.ndarray | None = None
    adapter: str | None = None


@dataclass
class Trial:
    """What happened in one repetition of the task.

    States are sampled at t_0..t_N (N + 1 rows), commands over the N steps between them
    (command i is held over [t_i, t_{i+1})).

    Attributes:
        index: 1 for the first trial.
        desired: the desired motion.
        q, v: true link positions and velocities, (N + 1, dof).
        q_measured, v_measured: what the sensors read (with noise, if any), (N + 1, dof).
        u: command applied after saturation, (N, dof).
        u_feedback, u_feedforward: the controller's two parts, before saturation, (N, dof).
        saturated_steps: steps in which at least one joint hit its effort limit.
        motor_q, motor_v: motor positions and velocities (flexible joints), or None.
        force: measured contact force (N), (N + 1, m), or None.
        force_desired: desired contact force (N), (N + 1, m), or None.
        record: what the law recorded of the trial (:class:`LawRecord` or its own subclass).
        figures: further figures of the trial by name that the run or a caller adds
            (``payload_change_kg``, ``replay_gap``, a case study's); free-form, into the
            trial's JSON entry beside the law's.
    """

    index: int
    desired: Trajectory
    q: np.ndarray
    v: np.ndarray
    q_measured: np.ndarray
    v_measured: np.ndarray
    u: np.ndarray
    u_feedback: np.ndarray
    u_feedforward: np.ndarray
    saturated_steps: int = 0
    motor_q: np.ndarray | None = None
    motor_v: np.ndarray | None = None
    force: np.ndarray | None = None
    force_desired: np.ndarray | None = None
    record: LawRecord = field(default_factory=LawRecord)
    figures: dict[str, Any] = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        """Sample times, s."""
        return self.desired.t

    @property
    def error(self) -> np.ndarray:
        """Position error e = q - q_d (true state), (N + 1, dof)."""
        return self.q - self.desired.q

    @property
    def velocity_error(self) -> np.ndarray:
        """Velocity error e' = q' - q_d', (N + 1, dof)."""
        return self.v - self.desired.v

    @property
    def measured_error(self) -> np.ndarray:
        """Position error as the sensors saw it, (N + 1, dof)."""
        return self.q_measured - self.desired.q

    @property
    def measured_velocity_error(self) -> np.ndarray:
        """Velocity error as the sensors saw it, (N + 1, dof)."""
        return self.v_measured - self.desired.v

    def as_told(self, known_delay: int) -> Trial:
        """This trial as a law told that its readings arrive ``known_delay`` samples late sees it.

        The same series (no copies); the desired motion and force are ``known_delay`` samples
        late (:meth:`~replearn.motion.reference.Reference.delayed`), the motion that law was
        given, so its ``measured_error`` is the late reading against the late motion. 0: this
        trial itself.
        """
        if known_delay == 0:
            return self
        told = Reference(self.desired, self.force_desired).delayed(known_delay)
        return replace(self, desired=told.trajectory, force_desired=told.force)

    def summary(self) -> TrialSummary:
        """The figures of this trial (:class:`TrialSummary`), the law's and the run's included."""
        return TrialSummary.of(self)

    def metrics(self) -> dict[str, float]:
        """The per-trial figures of :func:`trial_metrics`."""
        return trial_metrics(self)


def rms(x: np.ndarray) -> float:
    """Root mean square over all samples and joints."""
    return float(np.sqrt(np.mean(np.square(x))))


def feedback_share(u_feedback: np.ndarray, u_feedforward: np.ndarray) -> float:
    """How much of the command the feedback gives: sum|u_fb| / (sum|u_fb| + sum|u_ff|).

    1 for pure feedback, 0 for pure feedforward; the thesis's figs. 8.21-8.22 show the
    command moving from the feedback to the feedforward as trials go on.
    """
    fb = float(np.sum(np.abs(u_feedback)))
    ff = float(np.sum(np.abs(u_feedforward)))
    return fb / (fb + ff) if fb + ff > 0 else 0.0


@dataclass(slots=True)
class TrialSummary:
    """The figures of one trial: what a History keeps of every trial, and its JSON entry.

    Errors are of the true state (not the noisy measurement): rad, or m for prismatic
    joints; commands in N m (N for prismatic joints); force errors in N.

    Attributes:
        trial: the trial's number (1 for the first).
        max_abs_error: max over time and joints of |e|.
        rms_error, rms_velocity_error: RMS of e and e' over time and joints.
        abs_sum_error, abs_sum_velocity_error: sum of |e| (|e'|) over samples and joints,
            the thesis's "absolute sum" (figs. 8.13-8.14).
        feedback_share: see :func:`feedback_share`.
        rms_command: RMS of the applied command over steps and joints.
        saturated_steps: steps with a joint at its effort limit.
        rms_feedback, rms_feedforward: RMS of the two parts of the command (figs. 8.21-8.22);
            not in the JSON entry (its feedback share says how they compare), so None in a
            summary read back from one.
        mean_abs_force_error, max_abs_force_error, rms_force_error: |f - f_d| (its mean,
            its max, its RMS) where there is a force (over the law's
            :attr:`LawRecord.force_mask`), else None.
        figures: further figures by name: the law's own (:attr:`LawRecord.figures`) and
            the run's or a caller's (:attr:`Trial.figures`); free-form.
    """

    trial: int
    max_abs_error: float
    rms_error: float
    rms_velocity_error: float
    abs_sum_error: float
    abs_sum_velocity_error: float
    feedback_share: float
    rms_command: float
    saturated_steps: int
    rms_feedback: float | None = None
    rms_feedforward: float | None = None
    mean_abs_force_error: float | None = None
    max_abs_force_error: float | None = None
    rms_force_error: float | None = None
    figures: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def of(cls, trial: Trial) -> TrialSummary:
        """The figures of a trial, from its time series and what its law recorded."""
        e, ev = trial.error, trial.velocity_error
        force_errors: dict[str, float] = {}
        if trial.force is not None and trial.force_desired is not None:
            ef = trial.force - trial.force_desired
            # A law may say which samples count (a wall is touched only part-time).
            mask = trial.record.force_mask
            if mask is not None and np.any(mask):
                ef = ef[np.asarray(mask, bool)]
            force_errors = {
                "mean_abs_force_error": float(np.mean(np.abs(ef))),
                "max_abs_force_error": float(np.max(np.abs(ef))),
                "rms_force_error": rms(ef),
            }
        return cls(
            trial=trial.index,
            max_abs_error=float(np.max(np.abs(e))),
            rms_error=rms(e),
            rms_velocity_error=rms(ev),
            abs_sum_error=float(np.sum(np.abs(e))),
            abs_sum_velocity_error=float(np.sum(np.abs(ev))),
            feedback_share=feedback_share(trial.u_feedback, trial.u_feedforward),
            rms_command=rms(trial.u),
            saturated_steps=int(trial.saturated_steps),
            rms_feedback=rms(trial.u_feedback),
            rms_feedforward=rms(trial.u_feedforward),
            figures={**_plain(trial.record.figures), **_plain(trial.figures)},
            **force_errors,
        )

    def metrics(self) -> dict[str, Any]:
        """The figures keyed as :func:`trial_metrics` (force errors where there is a force)."""
        out: dict[str, Any] = {name: getattr(self, name) for name in _METRIC_NAMES}
        if self.mean_abs_force_error is not None:
            out["mean_abs_force_error"] = self.mean_abs_force_error
            out["max_abs_force_error"] = self.max_abs_force_error
        if self.rms_force_error is not None:
            out["rms_force_error"] = self.rms_force_error
        return out

    def to_dict(self) -> dict[str, Any]:
        """The trial's entry in the JSON of ``replearn run``: :meth:`metrics` and ``figures``."""
        return {**self.metrics(), **self.figures}

    @classmethod
    def from_dict(cls, entry: dict[str, Any]) -> TrialSummary:
        """A summary from a JSON entry (:meth:`to_dict`'s form; unknown keys go to ``figures``)."""
        names = {f.name for f in fields(cls)} - {"figures"}
        known = {k: v for k, v in entry.items() if k in names}
        return cls(**known, figures={k: v for k, v in entry.items() if k not in names})


_METRIC_NAMES = (
    "trial",
    "max_abs_error",
    "rms_error",
    "rms_velocity_error",
    "abs_sum_error",
    "abs_sum_velocity_error",
    "feedback_share",
    "rms_command",
    "saturated_steps",
)


def _plain(d: dict[str, Any]) -> dict[str, Any]:
    """Figures as JSON keeps them: arrays as lists, numpy scalars as numbers."""
    out = {}
    for k, v in d.items():
        if isinstance(v, np.ndarray):
            out[k] = v.tolist()
        elif isinstance(v, np.generic):
            out[k] = v.item()
        else:
            out[k] = v
    return out


def trial_metrics(trial: Trial) -> dict[str, float]:
    """The figures of one trial, keyed as in the JSON of ``replearn run``.

    The fields of :class:`TrialSummary` but ``figures`` and the two RMS parts of the command;
    the force errors only where there is a force.
    """
    return TrialSummary.of(trial).metrics()
