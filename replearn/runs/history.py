"""Every trial of a run, its per-trial figures, and the JSON of ``replearn run``."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from replearn.core.trial import Trial

TABLE_COLUMNS = (
    ("trial", "trial", "{:>5d}"),
    ("max_abs_error", "max|e|", "{:>10.3e}"),
    ("rms_error", "RMS e", "{:>10.3e}"),
    ("rms_velocity_error", "RMS e'", "{:>10.3e}"),
    ("feedback_share", "fb share", "{:>8.3f}"),
)


@dataclass
class History:
    """The trials of one run, in order, with what was run.

    Attributes:
        robot: the true robot's name.
        dof: its degrees of freedom.
        controller: the controller's name.
        dt: sample time, s.
        duration: trial length, s.
        trials: the trials, first to last.
        info: anything else worth keeping in the JSON (trajectory, model error, seed, ...).
    """

    robot: str
    dof: int
    controller: str
    dt: float
    duration: float
    trials: list[Trial] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)
    #: the true robot object (for drawing); not part of the JSON.
    true_robot: Any = field(default=None, repr=False, compare=False)
    #: world direction of each measured force component, (m, 3) or (steps + 1, m, 3), for
    #: drawing the force (:attr:`replearn.motion.reference.Reference.force_axes`); None without one.
    force_axes: np.ndarray | None = field(default=None, repr=False, compare=False)
    #: how the run ended: 'complete', 'stopped: ...', 'interrupted', 'diverged: ...'
    #: ('running' while trials are still to come).
    status: str = "running"
    #: the run's description (:class:`replearn.runs.config.RunConfig`) where it came from one.
    config: Any = field(default=None, repr=False, compare=False)

    def __len__(self) -> int:
        return len(self.trials)

    def __iter__(self) -> Iterator[Trial]:
        return iter(self.trials)

    def __getitem__(self, k: int) -> Trial:
        return self.trials[k]

    def metrics(self) -> list[dict[str, float]]:
        """One dict of figures per trial (:func:`replearn.core.trial.trial_metrics`)."""
        return [t.metrics() for t in self.trials]

    def series(self, key: str) -> list[float]:
        """One figure over the trials, e.g. ``series("rms_error")``."""
        return [m[key] for m in self.metrics()]

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``replearn run``: what was run, then one entry of figures per trial."""
        out: dict[str, Any] = {
            "robot": self.robot,
            "dof": self.dof,
            "controller": self.controller,
            "dt": self.dt,
            "duration": self.duration,
        }
        out.update(self.info)
        if self.force_axes is not None:
            out["force_axes"] = np.asarray(self.force_axes, float).tolist()
        out["status"] = self.status
        if self.config is not None:
            out["config"] = self.config.to_dict()
        out["trials"] = [_jsonable(m) for m in self.metrics()]
        extras = [t.extras.get("summary") for t in self.trials]
        if any(e is not None for e in extras):
            for entry, extra in zip(out["trials"], extras, strict=True):
                if extra is not None:
                    entry.update(_jsonable(extra))
        return out

    def table(self) -> str:
        """A text table, one row per trial (trial, max |e|, RMS e, RMS e', feedback share).

        The mean force error where there is a force, and the steps clipped at the effort
        limits where any trial was clipped.
        """
        metrics = self.metrics()
        cols = list(TABLE_COLUMNS)
        if metrics and "mean_abs_force_error" in metrics[0]:
            cols.append(("mean_abs_force_error", "mean|f-fd|", "{:>10.3e}"))
        if any(m["saturated_steps"] for m in metrics):
            # Steps clipped at the effort limits: the figures above say less when this is large.
            cols.append(("saturated_steps", "clipped", "{:>7d}"))
        head = "  ".join(
            f"{label:>{len(fmt.format(0 if fmt.endswith('d}') else 0.0))}}"
            for key, label, fmt in cols
        )
        rows = [head]
        for m in metrics:
            rows.append("  ".join(fmt.format(m[key]) for key, _, fmt in cols))
        return "\n".join(rows)

    def plot(self, path: str | None = None, **kwargs: Any) -> Any:
        """Figures of this run (:func:`replearn.viz.figures.plot_history`)."""
        from replearn.viz.figures import plot_history

        return plot_history(self, path, **kwargs)


def _jsonable(d: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in d.items():
        if isinstance(v, np.ndarray):
            out[k] = v.tolist()
        elif isinstance(v, np.generic):
            out[k] = v.item()
        else:
            out[k] = v
    return out
