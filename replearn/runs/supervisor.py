"""The trial loop's supervisor: back to the best trial's memory when a trial gets worse.

After every trial (:meth:`Supervisor.review`) the supervisor compares the trial with the best
so far. Each figure has a level: the trial's value, or with sensor noise or a payload that
varies (trials that scatter by themselves) the median of the last :data:`SMOOTH` trials. A
trial *rose* when

- its RMS error's level is above the lowest so far by more than the margin m:
  e_k > e_low (1 + m) + 1e-7 rad;
- on a surface or a wall, its RMS force error's level is above the lowest so far by more
  than the margin: f_k > f_low (1 + m) + 1e-3 N (the mean |f - f_d| of a summary that has
  no RMS, one read back from an older JSON);
- its clipped steps' level is above the least so far by more than the margin plus 1 % of
  the trial's steps: c_k > c_low (1 + m) + 0.01 steps;
- or a measurement or a command of it is NaN or inf.

The trials a teacher drives (``Controller.teaching``: trial 1 of the neural laws) are
not compared: the best is the best of the law's own trials, from the one after them.

The margin m is :data:`BASE_MARGIN` (10 %), at least :data:`NOISE_MARGIN` (50 %) when the
trials scatter by themselves, widened to :data:`SCATTER_WIDTH` times the scatter the run
has shown (one trial's relative spread, from the changes from one trial to the next over
the last :data:`WINDOW` trials), at most :data:`MAX_MARGIN` (100 %). The best trial is the
one with the lowest RMS error.

After a rise the law's memory is put back to the one the best trial ran on
(``Controller.load_memory``), the law is asked to reduce its learning gain
(``Controller.back_off(FACTOR)``), the risen trial is not learnt from, and the next trial
starts from the best memory with the lower gain. A law that cannot reduce its gain, or one
that has backed off :data:`MAX_BACK_OFFS` times, stops learning: the loop no longer calls
its ``learn`` and the trials go on with the best memory.

A trial that diverges (:class:`~replearn.runs.simulate.DivergenceError`) stops learning,
not the robot: back to the best memory, and the trials go on without learning. A divergence
of a trial that ran on the best memory (nothing learnt since) ends the run as before.

A memory that is not finite after an update (a NaN or an inf in a learnt table) is a rise:
back to the best memory, gain reduced.

Each intervention is one :class:`~replearn.errors.ReplearnWarning` line (trial, what rose,
what was done) and one :class:`Event` in ``history.annotations["supervisor"]``. With ``act=False``
the supervisor only watches: it keeps the best trial's memory (what ``--save-memory``
writes) and never intervenes (``--supervise off``).

Between the rounds of ``replearn learn`` (a robot plays each trial) the supervisor's state is
a :class:`Record` (:meth:`Supervisor.record`, :meth:`Supervisor.resume`), kept in the memory
file a round writes (:mod:`replearn.runs.offline`). Readings and measurements:
``docs/readings.md`` (replearn.runs.supervisor).
"""

from __future__ import annotations

import math
import warnings
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from replearn.errors import ReplearnError, ReplearnWarning
from replearn.runs.record import Event, FigureState, Record, Seen

__all__ = ["Event", "FigureState", "Record", "Seen", "Supervisor", "supervisor_for"]

if TYPE_CHECKING:
    from replearn.controllers.base import Controller
    from replearn.core.trial import Trial

#: the relative margin a trial may rise above the best before the supervisor acts.
BASE_MARGIN = 0.10
#: the least margin with sensor noise (``--noise``): a noisy run's best is a lucky draw.
NOISE_MARGIN = 0.50
#: the margin is at least this many times the relative scatter of one trial's figure.
SCATTER_WIDTH = 8.0
#: the most margin, however much the run has scattered (a trial at twice the best).
MAX_MARGIN = 1.0
#: how many of the last trial-to-trial changes the scatter is taken from (at least 5).
WINDOW = 20
#: what a law's learning gain is multiplied by at each back-off.
FACTOR = 0.5
#: after this many back-offs the law stops learning (its gain is then FACTOR^8 = 1/256).
MAX_BACK_OFFS = 8
#: a rise of the RMS error must also exceed this, rad (far below any encoder's resolution).
RMS_FLOOR = 1e-7
#: a rise of the RMS force error must also exceed this, N.
FORCE_FLOOR = 1e-3
#: clipped steps rise when they exceed the least so far by the margin and this share of steps.
CLIPPED_SHARE = 0.01
#: with noise, each figure is the median of the last this many trials (one trial's luck).
SMOOTH = 3


@dataclass
class _Best:
    """The best trial so far (lowest RMS error) and the memory it ran on."""

    trial: int
    rms: float
    memory: dict[str, np.ndarray] | None


class _Figure:
    """One figure of the trials (RMS error, force error, clipped steps) as the rules read it.

    Its level is the trial's value, or with ``smooth`` > 1 the median of the last ``smooth``
    kept trials with it; ``best`` is the lowest level so far; ``changes`` the relative changes
    from one kept trial to the next (the run's scatter).
    """

    def __init__(self, smooth: int) -> None:
        self.window: deque[float] = deque(maxlen=smooth)
        self.changes: deque[float] = deque(maxlen=WINDOW)
        self.last: float | None = None
        self.best: float | None = None

    def level(self, value: float) -> float:
        """The level with ``value`` as the newest trial."""
        values = [*self.window, value][-(self.window.maxlen or 1) :]
        return float(np.median(values))

    def keep(self, value: float) -> None:
        """Take a trial's value into the window, the scatter and the best level."""
        if self.last is not None and self.last > 0:
            self.changes.append(value / self.last - 1.0)
        level = self.level(value)
        self.window.append(value)
        self.last = value
        self.best = level if self.best is None else min(self.best, level)

    def restart(self) -> None:
        """After going back to the best memory: the trials before say nothing of the next."""
        self.window.clear()
        self.last = None

    def state(self) -> FigureState:
        """What it remembers, as a :class:`FigureState`."""
        return FigureState(tuple(self.window), tuple(self.changes), self.last, self.best)

    def resume(self, state: FigureState) -> None:
        """Remember what ``state`` says (its window cut to this figure's length)."""
        self.window.clear()
        self.window.extend(state.window)
        self.changes.clear()
        self.changes.extend(state.changes)
        self.last, self.best = state.last, state.best

    def spread(self) -> float | None:
        """One trial's relative scatter (from 5 changes on), else None.

        1.4826 x the median absolute deviation of the changes (a standard deviation), over
        sqrt(2): a change is the difference of two trials' scatter.
        """
        if len(self.changes) < 5:
            return None
        d = np.asarray(self.changes)
        return 1.4826 * float(np.median(np.abs(d - np.median(d)))) / math.sqrt(2.0)


def finite_state(state: dict[str, np.ndarray]) -> str | None:
    """The name of the first numeric array of a memory that holds NaN or inf, else None."""
    for name, value in state.items():
        a = np.asarray(value)
        if a.dtype.kind in "fc" and not np.all(np.isfinite(a)):
            return name
    return None


class Supervisor:
    """Watches the trials of one run and, with ``act``, keeps the law from getting worse.

    The trial loop (:func:`replearn.runs.loop.learn`) calls :meth:`start` once the law is
    reset, :meth:`review` after each trial (it says whether to learn from it), :meth:`learnt`
    after each update, and :meth:`diverged` when a trial blew up. See the module for the rules.

    Args:
        act: intervene (True) or only watch and keep the best memory (False).
        noise: the trials scatter by themselves (sensor noise, a payload that varies): the
            margin is at least :data:`NOISE_MARGIN` and each figure the median of the last
            :data:`SMOOTH` trials.
    """

    def __init__(self, act: bool = True, noise: bool = False) -> None:
        self.act = act
        self.noise = noise
        self.events: list[Event] = []
        self.learning = True
        #: what :meth:`review` said of the last trial (whether the law may learn from it).
        self.learns_last = True
        self.back_offs = 0
        self.gain_scale = 1.0
        #: the factors the law's back_off accepted, in order (their product: gain_scale).
        self.factors: list[float] = []
        #: every reviewed trial's figures.
        self.seen: list[Seen] = []
        self.controller: Controller | None = None
        self._best: _Best | None = None
        self._current: dict[str, np.ndarray] | None = None
        self._fresh = True  # the memory in use is the best's, nothing learnt since
        smooth = SMOOTH if noise else 1
        self._rms, self._force, self._clipped = _Figure(smooth), _Figure(smooth), _Figure(smooth)
        self._steps = 0
        self._force_name = "RMS force error"
        self._info: dict[str, Any] | None = None

    # -- the loop's calls ------------------------------------------------------------------
    def start(self, controller: Controller, steps: int, info: dict[str, Any] | None = None) -> None:
        """Bind to the (reset, possibly loaded) law before the first trial of ``steps`` steps.

        ``info``: a History's ``annotations``, where the events are listed (under 'supervisor').
        """
        self.controller = controller
        self._steps = steps
        self._info = info
        self._current = self._snapshot()
        self._fresh = True

    def review(self, trial: Trial, metrics: dict[str, float] | None = None) -> bool:
        """Compare a finished trial with the best; act on a rise. Whether to learn from it."""
        m = trial.metrics() if metrics is None else metrics
        self.learns_last = self._review(trial, m)
        force = m.get("rms_force_error")
        if force is None:
            force = m.get("mean_abs_force_error")
        self.seen.append(
            Seen(
                trial.index,
                float(m["rms_error"]),
                None if force is None else float(force),
                float(m["saturated_steps"]),
                self.learns_last,
            )
        )
        return self.learns_last

    def _review(self, trial: Trial, m: dict[str, float]) -> bool:
        rms, force = float(m["rms_error"]), m.get("rms_force_error")
        self._force_name = "RMS force error"
        if force is None:
            force, self._force_name = m.get("mean_abs_force_error"), "mean force error"
        clipped = float(m["saturated_steps"])
        acting = self.act and self.learning
        if not _finite_trial(trial):
            if acting:
                return self._rise(trial.index, "a measurement or command is NaN or inf")
            return self.learning
        assert self.controller is not None
        if self.controller.teaching:
            return self.learning  # a teacher's trial: the law's own are compared from the next
        risen = self._risen(rms, force, clipped)
        if risen is not None and acting:
            return self._rise(trial.index, risen)
        self._rms.keep(rms)
        if force is not None:
            self._force.keep(float(force))
        self._clipped.keep(clipped)
        if self._best is None or rms < self._best.rms:
            self._best = _Best(trial.index, rms, self._current)
        return self.learning

    def learnt(self, trial: Trial) -> None:
        """After the law learnt from ``trial``: keep its new memory, refuse a non-finite one."""
        self._fresh = False
        state = self._snapshot()
        bad = None if state is None else finite_state(state)
        if bad is not None and self.act:
            self._rise(trial.index, f"its update made the memory '{bad}' NaN or inf")
            return
        self._current = state

    def update_failed(self, error: Exception, index: int) -> bool:
        """The law's update after trial ``index`` raised a numerical error (a singular matrix).

        As a non-finite update: back to the best memory with the gain reduced (or learning
        stopped), one line. Returns False where the run cannot go on (not acting: the raw law).
        """
        if not self.act:
            return False
        self._fresh = False
        self._rise(index, f"its update failed ({type(error).__name__}: {error})")
        return True

    def diverged(self, error: ReplearnError, index: int) -> bool:
        """A trial blew up: True if the run goes on (learning stopped), False to end it."""
        best = self._best
        if not self.act or self._fresh or best is None or best.memory is None:
            return False
        self._restore()
        self.learning = False
        for figure in (self._rms, self._force, self._clipped):
            figure.restart()
        self._event(
            index,
            f"diverged ({error})",
            f"learning stops; the trials go on with trial {best.trial}'s memory",
        )
        return True

    # -- what execute asks after the run ---------------------------------------------------
    @property
    def best_trial(self) -> int | None:
        """The index of the best trial (lowest RMS error), None before the first."""
        return None if self._best is None else self._best.trial

    def best_memory(self) -> tuple[int, dict[str, np.ndarray]] | None:
        """The best trial's index and the memory it ran on (not copied: do not change it).

        None before the first trial, or for a law that keeps no memory.
        """
        if self._best is None or self._best.memory is None:
            return None
        return self._best.trial, self._best.memory

    def restore_best(self) -> int | None:
        """Put the best trial's memory back into the law; the trials that memory learnt from.

        None where there is nothing to put back: no trial finished, or the law keeps no memory.
        """
        if self._best is None or self._best.memory is None:
            return None
        self._restore()
        return self._best.trial - 1

    # -- from one round to the next (replearn learn) ----------------------------------------
    def record(self) -> Record:
        """The state :meth:`resume` takes up in the next round, with what was seen."""
        best = self._best
        return Record(
            seen=tuple(self.seen),
            best_trial=None if best is None else best.trial,
            best_rms=None if best is None else best.rms,
            best_memory=None if best is None else best.memory,
            back_offs=self.back_offs,
            factors=tuple(self.factors),
            learning=self.learning,
            figures=(self._rms.state(), self._force.state(), self._clipped.state()),
            events=tuple(self.events),
        )

    def resume(self, record: Record) -> None:
        """Take up a past round's state (before :meth:`start`): best, back-offs, figures.

        The law's gain is not touched: the caller re-applies ``record.factors`` through
        ``Controller.back_off`` on the law it resets.
        """
        self.seen = list(record.seen)
        self.events = list(record.events)
        self.back_offs = record.back_offs
        self.factors = list(record.factors)
        self.gain_scale = record.gain_scale
        self.learning = record.learning
        self._best = None
        if record.best_trial is not None and record.best_rms is not None:
            self._best = _Best(record.best_trial, record.best_rms, record.best_memory)
        figures = (self._rms, self._force, self._clipped)
        for figure, state in zip(figures, record.figures, strict=True):
            figure.resume(state)

    # -- the rules -------------------------------------------------------------------------
    def margin(self, figure: str = "rms") -> float:
        """The relative margin now of 'rms' or 'force' (see the module), capped."""
        m = max(BASE_MARGIN, NOISE_MARGIN if self.noise else 0.0)
        spread = (self._force if figure == "force" else self._rms).spread()
        if spread is not None:
            m = max(m, SCATTER_WIDTH * spread)
        return min(m, MAX_MARGIN)

    def _risen(self, rms: float, force: float | None, clipped: float) -> str | None:
        """What rose above its best level by more than the margin, in words; None if nothing."""
        best = self._best
        if best is None:
            return None
        m = self.margin()
        level, lowest = self._rms.level(rms), self._rms.best
        if lowest is not None and level > lowest * (1 + m) + RMS_FLOOR:
            if not self.noise:
                return (
                    f"RMS error {level:.4g} rad is {level / lowest:.4g} x the best "
                    f"({lowest:.4g} rad, trial {best.trial}; margin {m:.0%})"
                )
            return (
                f"the median RMS error of the last {SMOOTH} trials, {level:.4g} rad, is "
                f"{level / lowest:.4g} x the lowest so far ({lowest:.4g} rad; best trial "
                f"{best.trial}; margin {m:.0%})"
            )
        of = f"the median of the last {SMOOTH} trials' " if self.noise else ""
        lowest = self._force.best
        if force is not None and lowest is not None:
            mf = self.margin("force")
            level = self._force.level(float(force))
            if level > lowest * (1 + mf) + FORCE_FLOOR:
                return (
                    f"{of}{self._force_name} {level:.4g} N is {level / lowest:.4g} x the lowest "
                    f"so far ({lowest:.4g} N; margin {mf:.0%})"
                )
        lowest = self._clipped.best
        level = self._clipped.level(clipped)
        if lowest is not None and level > lowest * (1 + m) + math.ceil(CLIPPED_SHARE * self._steps):
            return (
                f"{of}steps clipped at the effort limits {level:.0f}, against {lowest:.0f} at "
                f"the least so far (margin {m:.0%} + {CLIPPED_SHARE:.0%} of the steps)"
            )
        return None

    def _rise(self, index: int, what: str) -> bool:
        """Back to the best memory, the gain reduced (or learning stopped). False: no learn."""
        controller = self.controller
        assert controller is not None
        best = self._best
        if best is None or best.memory is None:
            self.learning = False
            self._event(
                index,
                what,
                "the law keeps no memory to go back to (or no trial was better): learning stops",
            )
            return False
        self._restore()
        self.back_offs += 1
        for figure in (self._rms, self._force, self._clipped):
            figure.restart()  # the next trial replays the best memory
        if self.back_offs > MAX_BACK_OFFS:
            self.learning = False
            action = (
                f"back to trial {best.trial}'s memory; {controller.name} has backed off "
                f"{MAX_BACK_OFFS} times already, so learning stops"
            )
        elif controller.back_off(FACTOR):
            self.gain_scale *= FACTOR
            self.factors.append(FACTOR)
            action = (
                f"back to trial {best.trial}'s memory, {controller.name}'s learning gain x "
                f"{FACTOR:g} (now {self.gain_scale:.3g} of the start)"
            )
        else:
            self.learning = False
            action = (
                f"back to trial {best.trial}'s memory; {controller.name} cannot lower its "
                "learning gain, so learning stops"
            )
        self._event(index, what, action)
        return False

    # -- memory ----------------------------------------------------------------------------
    def _snapshot(self) -> dict[str, np.ndarray] | None:
        """The law's memory now (copied), None for a law that keeps none."""
        assert self.controller is not None
        try:
            return self.controller.memory_state()
        except ReplearnError:
            return None

    def _restore(self) -> None:
        assert self.controller is not None and self._best is not None
        memory = self._best.memory
        assert memory is not None
        self.controller.load_memory({k: np.array(v, copy=True) for k, v in memory.items()})
        self._current = memory
        self._fresh = True

    def _event(self, index: int, what: str, action: str) -> None:
        event = Event(index, what, action)
        self.events.append(event)
        if self._info is not None:
            self._info["supervisor"] = [e.to_dict() for e in self.events]
        warnings.warn(event.line(), ReplearnWarning, stacklevel=4)


def supervisor_for(supervise: bool | Supervisor, noise: bool) -> Supervisor | None:
    """The Supervisor of ``learn(supervise=...)``: a new one for True, None for False."""
    if isinstance(supervise, Supervisor):
        return supervise
    return Supervisor(noise=noise) if supervise else None


def _finite_trial(trial: Trial) -> bool:
    """Whether every measured and commanded sample of a trial is finite."""
    arrays = (trial.q_measured, trial.v_measured, trial.u, trial.force)
    return all(a is None or bool(np.all(np.isfinite(a))) for a in arrays)
