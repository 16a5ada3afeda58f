"""What every thesis case reports: its runs, and each claim beside what was measured."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from replearn.controllers.registry import controller_class
from replearn.model.loading import load_robot
from replearn.model.robot import Robot
from replearn.runs.history import History
from replearn.runs.outputs import write_atomically

#: the options that run a law as the thesis prints it, where our default differs: the
#: Q-filter and forgetting that some laws have on by default so that they hold over
#: thousands of trials (docs/readings.md, "All day: defaults that hold").
AS_PRINTED: dict[str, Any] = {"qfilter": 0.0, "forgetting": 0.0}


def as_printed(law: str, gains: dict[str, Any] | None = None) -> dict[str, Any]:
    """``gains`` plus the :data:`AS_PRINTED` options whose default in ``law`` differs.

    Args:
        law: a ``--controller`` name.
        gains: the case's own options for it (they win over :data:`AS_PRINTED`).
    """
    options = controller_class(law).Options
    defaults = options()
    printed = {
        name: value
        for name, value in AS_PRINTED.items()
        if name in options.names() and getattr(defaults, name) != value
    }
    return {**printed, **(gains or {})}


@dataclass(frozen=True)
class Claim:
    """A statement of the thesis (or of an issue) and the number measured for it.

    Attributes:
        claim: the statement, with the figure it is about.
        measured: the measured number (or a short dict of numbers).
        holds: whether the measurement bears the claim out.
    """

    claim: str
    measured: Any
    holds: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {"claim": self.claim, "measured": self.measured, "holds": bool(self.holds)}


@dataclass
class CaseResult:
    """The runs of one case and its claims; ``to_dict`` is the JSON of ``replearn reproduce``."""

    case: str
    runs: dict[str, History] = field(default_factory=dict)
    claims: list[Claim] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """``{"case", "runs": {name: run JSON}, "claims": [...], "notes": [...]}``."""
        return {
            "case": self.case,
            "runs": {name: h.to_dict() for name, h in self.runs.items()},
            "claims": [c.to_dict() for c in self.claims],
            "notes": list(self.notes),
        }

    def write_json(self, path: str | Path) -> None:
        """Write :meth:`to_dict` as JSON (atomically: a whole file or none)."""
        write_atomically(Path(path), json.dumps(self.to_dict(), indent=2))

    def report(self, key: str = "rms_error") -> str:
        """The runs' ``key`` per trial side by side, then every claim and its measurement."""
        names = list(self.runs)
        lines = [f"case {self.case}: {key} per trial"]
        width = max([12] + [len(n) for n in names])
        lines.append("trial " + " ".join(f"{n:>{width}}" for n in names))
        series = {n: self.runs[n].series(key) for n in names}
        longest = max((len(s) for s in series.values()), default=0)
        for k in range(longest):
            cells = [
                f"{series[n][k]:>{width}.4e}" if k < len(series[n]) else " " * width for n in names
            ]
            lines.append(f"{k + 1:>5d} " + " ".join(cells))
        lines.append("")
        lines.append("claims:")
        for c in self.claims:
            mark = "holds" if c.holds else "DOES NOT HOLD"
            lines.append(f"  [{mark}] {c.claim}\n      measured: {_fmt(c.measured)}")
        for note in self.notes:
            lines.append(f"  note: {note}")
        return "\n".join(lines)


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k} = {_fmt(v)}" for k, v in value.items())
    return str(value)


def ratio(
    history: History, key: str = "rms_error", first: int = 1, last: int | None = None
) -> float:
    """``key`` of trial ``last`` (default the final one) over that of trial ``first``."""
    series = history.series(key)
    end = series[-1] if last is None else series[last - 1]
    return float(end / series[first - 1]) if series[first - 1] else float("inf")


def is_thesis_arm(robot: Robot) -> bool:
    """Whether the robot is a planar two-link arm with a 'tip' (the thesis's arms)."""
    return robot.dof == 2 and robot.model.existFrame("tip")


def true_and_model(robot: str | None, thesis: str, thesis_model: str) -> tuple[Robot, Robot]:
    """A case's true robot and its controller's model.

    ``None`` (or the thesis arm's name) gives the thesis arm ``thesis`` and its model
    ``thesis_model``; any other robot gets its own ``nominal(0.2)`` as its model.

    Raises:
        ReplearnError: if a robot cannot be loaded.
    """
    if robot is None:
        return load_robot(thesis), load_robot(thesis_model)
    true = load_robot(robot)
    model = load_robot(thesis_model) if true.name == thesis else true.nominal(0.2)
    return true, model
