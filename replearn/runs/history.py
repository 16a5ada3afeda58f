"""A run's trials: every trial's figures, the time series of the trials kept, how it ended.

:meth:`History.to_dict` is the JSON of ``replearn run``: ``config`` (the RunConfig), ``resolved``
(what its defaults became), ``status`` and ``trials`` (one entry of figures per trial).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from enum import Enum, StrEnum
from typing import TYPE_CHECKING, Any

import numpy as np

from replearn.core.trial import Trial, TrialSummary
from replearn.errors import ReplearnError, Terminated
from replearn.runs.config import RunConfig

if TYPE_CHECKING:
    from replearn.model.robot import Robot
    from replearn.motion.reference import Reference
    from replearn.plants.base import Plant

#: (figure, column label, format); "{u}" in a label is the joints' unit (Resolved.unit).
TABLE_COLUMNS = (
    ("trial", "trial", "{:>5d}"),
    ("max_abs_error", "max|e| {u}", "{:>10.3e}"),
    ("rms_error", "RMS e {u}", "{:>10.3e}"),
    ("rms_velocity_error", "RMS e' {u}/s", "{:>10.3e}"),
    ("feedback_share", "fb share", "{:>8.3f}"),
)

#: what the table's "fb share" column is, for a line below it.
FEEDBACK_SHARE = (
    "fb share: the feedback's part of the command, sum|u_fb| / (sum|u_fb| + sum|u_ff|); "
    "it falls as the learnt feedforward takes over."
)


class RunStatus(StrEnum):
    """How a run ended (RUNNING while trials are still to come); a History's ``status``."""

    RUNNING = "running"
    #: every trial asked for was run.
    COMPLETE = "complete"
    #: it stopped early by a rule (``stop_rms``); the History's ``reason`` says which.
    STOPPED = "stopped"
    #: Ctrl-C or SIGTERM.
    INTERRUPTED = "interrupted"
    #: a trial blew up; the reason is the DivergenceError's message.
    DIVERGED = "diverged"


class Keep(Enum):
    """Which trials' time series a History keeps (the figures of every trial are kept)."""

    #: the first trial, the best one (lowest RMS error; the earliest of equals) and the last:
    #: memory that does not grow with the number of trials.
    FIRST_BEST_LAST = "first-best-last"
    #: every trial.
    ALL = "all"


def keep_of(value: Keep | str) -> Keep:
    """A :class:`Keep` from itself or its word ('first-best-last', 'all').

    Raises:
        ReplearnError: another word.
    """
    if isinstance(value, Keep):
        return value
    try:
        return Keep(value)
    except ValueError:
        words = ", ".join(f"'{k.value}'" for k in Keep)
        raise ReplearnError(f"keep is one of {words}; got {value!r}.") from None


@dataclass(frozen=True)
class Resolved:
    """What a run's defaults became: the JSON's ``resolved``, the header line's, the viewer's.

    Attributes:
        robot: the true robot's name.
        dof: its degrees of freedom (the joints that move).
        controller: the law's name as it ran (with its adapter's, over another plant).
        plant: the plant's kind ('rigid', 'flexible', 'constrained', 'contact', 'mujoco', ...).
        trajectory: the motion's name.
        dt: sample time, s.
        duration: trial length, s.
        model: the controller's model's name (the nominal one says its error).
        source: where the true robot was loaded from (a URDF path), or None.
        locked: joints the loader locked by itself (a gripper's).
        force_axes: world direction of each measured force component, (m, 3) or
            (steps + 1, m, 3) (:attr:`replearn.motion.reference.Reference.force_axes`);
            None without a force.
        motion_notes: how a motion file (or a Trajectory from Python) was read, or None.
        unit: the joint coordinates' unit ('rad', 'm', or 'rad|m' for an arm with both).
        plant_notes: what the plant simulates that the rigid model lacks (``--plant
            mujoco``: damping, dry friction), or None.
        differences: how the true robot and its loop differ from the URDF and from what
            the law is told, one clause each (:func:`replearn.runs.realistic.differences`).
    """

    robot: str
    dof: int
    controller: str
    plant: str
    trajectory: str
    dt: float
    duration: float
    model: str | None = None
    source: str | None = None
    locked: tuple[str, ...] = ()
    force_axes: np.ndarray | None = field(default=None, compare=False)
    motion_notes: str | None = None
    unit: str = "rad"
    plant_notes: str | None = None
    differences: tuple[str, ...] = ()

    @classmethod
    def of(cls, plant: Plant, controller: str, reference: Reference, model: Robot) -> Resolved:
        """What a run of ``controller`` (its name) on ``plant`` along ``reference`` resolves to."""
        trajectory = reference.trajectory
        robot = plant.robot
        return cls(
            robot=robot.name,
            dof=plant.dof,
            controller=controller,
            plant=plant.kind,
            trajectory=trajectory.name,
            dt=trajectory.dt,
            duration=trajectory.duration,
            model=model.name,
            source=robot.source,
            locked=tuple(getattr(robot, "auto_locked", ()) or ()),
            force_axes=reference.force_axes,
            unit=robot.position_unit,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``force_axes`` as nested lists)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["locked"] = list(self.locked)
        out["differences"] = list(self.differences)
        if self.force_axes is not None:
            out["force_axes"] = np.asarray(self.force_axes, float).tolist()
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Resolved:
        """From :meth:`to_dict`'s form (unknown keys are ignored)."""
        names = {f.name for f in dataclasses.fields(cls)}
        d = {k: v for k, v in data.items() if k in names}
        d["locked"] = tuple(d.get("locked") or ())
        d["differences"] = tuple(d.get("differences") or ())
        if d.get("force_axes") is not None:
            d["force_axes"] = np.asarray(d["force_axes"], float)
        return cls(**d)


@dataclass
class History:
    """The trials of one run, in order, with what was run and how it ended.

    Every trial's figures are kept (:attr:`summaries`); the time series (:class:`Trial`)
    of the trials that :attr:`keep` says: by default the first, the best (lowest RMS error)
    and the last, so a History of 5000 trials holds three. ``len(history)`` is the number of
    trials run; ``history[k]`` the trial at position k (0 for the first, -1 for the last),
    which must be kept; iterating gives the kept trials in order.

    Attributes:
        resolved: what the run's defaults became (:class:`Resolved`).
        keep: which trials' time series are kept (:class:`Keep`).
        summaries: the figures of every trial, first to last.
        trials: the kept trials, in order (every trial with ``Keep.ALL``).
        status: how the run ended (:class:`RunStatus`).
        reason: why it stopped or diverged (one line), else None.
        config: the RunConfig it was made from, or None (a run of :func:`replearn.learn`).
        annotations: what a caller adds about a run not made from a RunConfig (a case
            study's gains, surface, initial estimates); free-form, into the JSON.
        true_robot: the true robot (for drawing); not part of the JSON.
        memory_for: the trial whose memory ``save_memory`` / ``export_feedforward`` wrote
            (the best trial's, or with ``save_last`` the next trial's), else None; not part
            of the JSON.
    """

    resolved: Resolved
    keep: Keep = Keep.FIRST_BEST_LAST
    summaries: list[TrialSummary] = field(default_factory=list)
    trials: list[Trial] = field(default_factory=list)
    status: RunStatus = RunStatus.RUNNING
    reason: str | None = None
    config: RunConfig | None = field(default=None, repr=False, compare=False)
    annotations: dict[str, Any] = field(default_factory=dict)
    true_robot: Robot | None = field(default=None, repr=False, compare=False)
    memory_for: int | None = field(default=None, repr=False, compare=False)

    # -- what was run -------------------------------------------------------------------------
    @property
    def robot(self) -> str:
        """The true robot's name."""
        return self.resolved.robot

    @property
    def dof(self) -> int:
        """Its degrees of freedom."""
        return self.resolved.dof

    @property
    def controller(self) -> str:
        """The law's name as it ran."""
        return self.resolved.controller

    @property
    def dt(self) -> float:
        """Sample time, s."""
        return self.resolved.dt

    @property
    def duration(self) -> float:
        """Trial length, s."""
        return self.resolved.duration

    @property
    def force_axes(self) -> np.ndarray | None:
        """World direction of each measured force component (:attr:`Resolved.force_axes`)."""
        return self.resolved.force_axes

    # -- the trials ---------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.summaries)

    def __iter__(self) -> Iterator[Trial]:
        """The kept trials, in order (every trial with ``Keep.ALL``)."""
        return iter(self.trials)

    def __getitem__(self, k: int) -> Trial:
        """The trial at position ``k`` (0 for the first, -1 for the last).

        Raises:
            IndexError: no such position.
            ReplearnError: that trial's time series were not kept (:attr:`keep`).
        """
        n = len(self.summaries)
        if not isinstance(k, int | np.integer) or not -n <= k < n:
            raise IndexError(f"no trial at position {k!r}: this History has {n} trials.")
        number = self.summaries[k].trial
        for trial in self.trials:
            if trial.index == number:
                return trial
        kept = ", ".join(str(t.index) for t in self.trials)
        raise ReplearnError(
            f"trial {number}'s time series were not kept (keep '{self.keep.value}' keeps "
            f"trials {kept} of {n}); its figures are in history.summaries. Run with "
            "keep='all' (--keep all) to keep every trial."
        )

    @property
    def kept(self) -> tuple[int, ...]:
        """The numbers of the kept trials (1 for the first)."""
        return tuple(t.index for t in self.trials)

    def add(self, trial: Trial) -> TrialSummary:
        """Take a finished trial: its figures always, its time series as :attr:`keep` says."""
        summary = trial.summary()
        self.summaries.append(summary)
        self.trials.append(trial)
        if self.keep is Keep.FIRST_BEST_LAST and len(self.trials) > 2:
            # The best so far is always kept, so the best of the kept ones is the best of all.
            offset = self.summaries[0].trial
            best = min(self.trials, key=lambda t: self.summaries[t.index - offset].rms_error)
            wanted = {self.trials[0].index, best.index, trial.index}
            self.trials = [t for t in self.trials if t.index in wanted]
        return summary

    def end(self, status: RunStatus, reason: str | None = None) -> None:
        """Say how the run ended."""
        self.status, self.reason = status, reason

    # -- figures --------------------------------------------------------------------------------
    def metrics(self) -> list[dict[str, Any]]:
        """One dict of figures per trial (:meth:`replearn.core.trial.TrialSummary.metrics`)."""
        return [s.metrics() for s in self.summaries]

    def series(self, key: str) -> list[Any]:
        """One figure over the trials, e.g. ``series("rms_error")`` (a law's figures too)."""
        return [s.to_dict()[key] for s in self.summaries]

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``replearn run``: config, resolved, status, then one entry per trial."""
        out: dict[str, Any] = {
            "config": self.config.to_dict() if self.config is not None else None,
            "resolved": self.resolved.to_dict(),
            "status": {"state": self.status.value, "reason": self.reason},
        }
        if self.annotations:
            out["annotations"] = _jsonable(self.annotations)
        out["trials"] = [s.to_dict() for s in self.summaries]
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> History:
        """The figures, status and config of a result JSON (no time series: none are kept).

        Reads :meth:`to_dict`'s form and that of replearn before ``resolved`` (the run's
        facts at the top level, ``status`` as text such as 'diverged: ...').

        Raises:
            ReplearnError: not a result of ``replearn run``, or a bad config in it.
        """
        if "trials" not in data or not isinstance(data["trials"], list):
            raise ReplearnError("not a result of `replearn run --json`: it has no 'trials'.")
        config = RunConfig.from_dict(data["config"]) if data.get("config") else None
        if "resolved" in data:
            resolved = Resolved.from_dict(data["resolved"])
            status = data.get("status") or {}
            state, reason = status.get("state", "running"), status.get("reason")
        else:  # the layout of replearn before 'resolved': the run's facts at the top level
            resolved = Resolved.from_dict(
                {**data, "plant": data.get("plant", "rigid"), "locked": ()}
            )
            state, _, reason = str(data.get("status", "running")).partition(": ")
        return cls(
            resolved=resolved,
            summaries=[TrialSummary.from_dict(e) for e in data["trials"]],
            status=RunStatus(state),
            reason=reason or None,
            config=config,
            annotations=dict(data.get("annotations") or {}),
        )

    def table(self) -> str:
        """A text table, one row per trial (trial, max |e|, RMS e, RMS e', feedback share).

        The header gives the units (:attr:`Resolved.unit`). The mean force error (N) where
        there is a force, and the steps clipped at the effort limits where any trial was.
        """
        metrics = self.metrics()
        cols = list(TABLE_COLUMNS)
        if metrics and "mean_abs_force_error" in metrics[0]:
            cols.append(("mean_abs_force_error", "mean|f-fd| N", "{:>10.3e}"))
        if any(m["saturated_steps"] for m in metrics):
            # Steps clipped at the effort limits: the figures above say less when this is large.
            cols.append(("saturated_steps", "clipped steps", "{:>7d}"))
        labels = [label.format(u=self.resolved.unit) for _, label, _ in cols]
        widths = [
            max(len(label), len(fmt.format(0 if fmt.endswith("d}") else 0.0)))
            for label, (_, _, fmt) in zip(labels, cols, strict=True)
        ]
        rows = ["  ".join(f"{label:>{w}}" for label, w in zip(labels, widths, strict=True))]
        for m in metrics:
            cells = (fmt.format(m[key]) for key, _, fmt in cols)
            rows.append("  ".join(f"{c:>{w}}" for c, w in zip(cells, widths, strict=True)))
        return "\n".join(rows)

    def plot(self, path: str | None = None, **kwargs: Any) -> Any:
        """Figures of this run (:func:`replearn.viz.figures.plot_history`).

        The figures of every trial; the time series of the kept ones.
        """
        from replearn.viz.figures import plot_history

        return plot_history(self, path, **kwargs)


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during a run, with the History of the trials finished before it.

    Attributes:
        history: those trials (status INTERRUPTED).
        interrupt: the KeyboardInterrupt that stopped the run (a
            :class:`replearn.errors.Terminated` for SIGTERM).
    """

    def __init__(self, history: History, interrupt: KeyboardInterrupt) -> None:
        super().__init__(*interrupt.args)
        self.history = history
        self.interrupt = interrupt

    @property
    def terminated(self) -> bool:
        """Whether SIGTERM stopped it (else Ctrl-C)."""
        return isinstance(self.interrupt, Terminated)


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value
