"""The supervisor's state between two rounds of ``replearn learn``, as typed arrays.

:class:`Record` is what :meth:`replearn.runs.supervisor.Supervisor.record` gives after a round
and :meth:`~replearn.runs.supervisor.Supervisor.resume` takes up in the next; the memory file
a round writes carries it (``supervision/NAME`` members, :mod:`replearn.runs.offline`).
:class:`Event` is one intervention of the supervisor.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from replearn.errors import ReplearnError

#: the layout of a :class:`Record`'s arrays.
RECORD_VERSION = 1
#: the figures the rules watch, in the order of ``Record.figures``.
FIGURES = ("rms", "force", "clipped")


@dataclass(frozen=True)
class Event:
    """One intervention of the supervisor.

    Attributes:
        trial: the trial that rose or diverged (1 for the first).
        what: what was seen, in words with figures.
        action: what was done.
    """

    trial: int
    what: str
    action: str

    def line(self) -> str:
        """The one line of the warning."""
        return f"supervisor: trial {self.trial}: {self.what}; {self.action}."

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (``history.annotations["supervisor"]``)."""
        return asdict(self)


@dataclass(frozen=True)
class Seen:
    """One reviewed trial's figures, as :meth:`Supervisor.review` saw them.

    Attributes:
        trial: its index (1 for the first).
        rms: RMS position error (rad).
        force: RMS force error (N), None without a force.
        clipped: steps clipped at the effort limits.
        learns: whether the law was let learn from it.
    """

    trial: int
    rms: float
    force: float | None
    clipped: float
    learns: bool


@dataclass(frozen=True)
class FigureState:
    """What a figure's rules remember (:class:`_Figure`): its window, changes, last, best."""

    window: tuple[float, ...] = ()
    changes: tuple[float, ...] = ()
    last: float | None = None
    best: float | None = None


@dataclass(frozen=True)
class Record:
    """The supervisor's state between two rounds (``replearn learn``), and what it saw.

    Attributes:
        seen: every reviewed trial's figures, oldest first.
        best_trial, best_rms: the best trial (lowest RMS error, rad) so far, None before one.
        best_memory: the memory the best trial ran on (``Controller.memory_state``); not
            compared by ``==`` (arrays).
        back_offs: how many times the supervisor went back to the best memory.
        factors: the factors the law's ``back_off`` accepted, in order.
        learning: whether the law still learns.
        figures: the rules' state of the RMS error, force error and clipped steps.
        events: the interventions so far.
    """

    seen: tuple[Seen, ...] = ()
    best_trial: int | None = None
    best_rms: float | None = None
    best_memory: dict[str, np.ndarray] | None = field(default=None, compare=False)
    back_offs: int = 0
    factors: tuple[float, ...] = ()
    learning: bool = True
    figures: tuple[FigureState, FigureState, FigureState] = (
        FigureState(),
        FigureState(),
        FigureState(),
    )
    events: tuple[Event, ...] = ()

    @property
    def gain_scale(self) -> float:
        """The law's learning gain now over its gain as configured."""
        return float(np.prod(self.factors)) if self.factors else 1.0

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The record as named arrays (an NPZ's members; :meth:`from_arrays` reads them)."""
        none = math.nan
        out = {
            "version": np.array(RECORD_VERSION),
            "seen": np.array(
                [
                    [s.trial, s.rms, none if s.force is None else s.force, s.clipped, s.learns]
                    for s in self.seen
                ],
                float,
            ).reshape(-1, 5),
            "best": np.array(
                [] if self.best_trial is None else [self.best_trial, self.best_rms], float
            ),
            "best_has_memory": np.array(self.best_memory is not None),
            "back_offs": np.array(self.back_offs),
            "factors": np.array(self.factors, float),
            "learning": np.array(self.learning),
            "events": np.array(
                [[str(e.trial), e.what, e.action] for e in self.events], dtype=str
            ).reshape(-1, 3),
        }
        for name, f in zip(FIGURES, self.figures, strict=True):
            out[f"figure/{name}/window"] = np.array(f.window, float)
            out[f"figure/{name}/changes"] = np.array(f.changes, float)
            out[f"figure/{name}/last_best"] = np.array(
                [none if f.last is None else f.last, none if f.best is None else f.best]
            )
        for key, value in (self.best_memory or {}).items():
            out[f"best_memory/{key}"] = np.array(value, copy=True)
        return out

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], where: str) -> Record:
        """The record of :meth:`to_arrays`; ``where`` names the file in the error.

        Raises:
            ReplearnError: a member is missing or of the wrong shape or kind, or a number of
                it (the best memory's included) is NaN or inf where it must be finite.
        """
        try:
            return cls._from(arrays)
        except (KeyError, ValueError, TypeError, IndexError) as exc:
            raise ReplearnError(
                f"{where}: its supervision record is not readable ({type(exc).__name__}: "
                f"{exc}); the file was changed: write it again, or start a fresh record "
                "from a memory without one."
            ) from None

    @classmethod
    def _from(cls, a: dict[str, np.ndarray]) -> Record:
        if int(a["version"]) != RECORD_VERSION:
            raise ValueError(f"layout {int(a['version'])}, this replearn reads {RECORD_VERSION}")
        seen = np.asarray(a["seen"], float).reshape(-1, 5)
        if not np.all(np.isfinite(seen[:, [0, 1, 3, 4]])):
            raise ValueError("a trial's figures are NaN or inf")
        best = np.asarray(a["best"], float)
        if best.shape not in ((0,), (2,)) or not np.all(np.isfinite(best)):
            raise ValueError("'best' is not [trial, rms]")
        memory = {k[len("best_memory/") :]: v for k, v in a.items() if k.startswith("best_memory/")}
        for name, value in memory.items():
            if not (name.endswith("/record") and value.dtype.kind == "U") and not (
                value.dtype.kind in "biuf" and np.all(np.isfinite(value))
            ):
                raise ValueError(f"the best memory's '{name}' is not finite numbers")
        factors = np.asarray(a["factors"], float).reshape(-1)
        if not np.all((factors > 0) & (factors < 1)):
            raise ValueError("a back-off factor is not in (0, 1)")
        figures = []
        for name in FIGURES:
            last, low = np.asarray(a[f"figure/{name}/last_best"], float).reshape(2)
            figures.append(
                FigureState(
                    tuple(float(x) for x in np.asarray(a[f"figure/{name}/window"], float)),
                    tuple(float(x) for x in np.asarray(a[f"figure/{name}/changes"], float)),
                    None if math.isnan(last) else float(last),
                    None if math.isnan(low) else float(low),
                )
            )
        events = np.asarray(a["events"]).reshape(-1, 3)
        return cls(
            seen=tuple(
                Seen(int(t), float(r), None if math.isnan(f) else float(f), float(c), bool(s))
                for t, r, f, c, s in seen
            ),
            best_trial=int(best[0]) if best.size else None,
            best_rms=float(best[1]) if best.size else None,
            best_memory=memory if bool(a["best_has_memory"]) else None,
            back_offs=int(a["back_offs"]),
            factors=tuple(float(x) for x in factors),
            learning=bool(a["learning"]),
            figures=(figures[0], figures[1], figures[2]),
            events=tuple(Event(int(t), str(w), str(x)) for t, w, x in events),
        )
