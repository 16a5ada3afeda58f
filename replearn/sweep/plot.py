"""A sweep's figure: the last-trial / first-trial RMS error ratio against each swept axis.

One panel per axis, one line per robot or controller (whichever the sweep varies; both
where both do). Where other axes vary too, a point is the mean over them (a random axis is
drawn as points, not a line). Failed runs are left out and counted in the title. Every line
has a ``gid`` (``"ratio_<axis>_<label>"``) so a test can read the data back.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from replearn.viz.figures import save_figure


def _text(value: Any) -> str:
    if value is False:
        return "rigid"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list | tuple):
        return json.dumps(list(value))
    return str(value)


def plot_sweep(result: Any, path: str | Path | None = None) -> Figure:
    """Draw the ratio against each axis of ``result`` (a SweepResult); write it to ``path``."""
    spec = result.spec
    rows = result.table().select(["run", "status", "ratio_last_first", "robot", "controller"])
    rows = rows.to_pylist()
    runs = {r.index: r for r in result._reader().runs}
    ok = [
        r
        for r in rows
        if r["status"] not in ("error", "exception")
        and r["ratio_last_first"] is not None
        and math.isfinite(r["ratio_last_first"])
    ]
    robots = {r["robot"] for r in ok}
    controllers = {r["controller"] for r in ok}

    def label(r: dict[str, Any]) -> str:
        parts = []
        if len(robots) > 1 or len(controllers) <= 1:
            parts.append(r["robot"])
        if len(controllers) > 1:
            parts.append(r["controller"])
        return " / ".join(parts)

    axes = [a for a in spec.axes if a not in ("robot", "controller")] or spec.axes
    fig = Figure(figsize=(5.0 * len(axes), 4.0), layout="constrained")
    panels = fig.subplots(1, len(axes), squeeze=False)[0]
    failed = len(rows) - len(ok)
    for ax, axis in zip(panels, axes, strict=True):
        numeric = all(
            isinstance(runs[r["run"]].values[axis], int | float)
            and not isinstance(runs[r["run"]].values[axis], bool)
            for r in ok
        )
        categories: list[str] = []
        if not numeric:
            for r in ok:
                t = _text(runs[r["run"]].values[axis])
                if t not in categories:
                    categories.append(t)
        groups: dict[str, dict[Any, list[float]]] = defaultdict(lambda: defaultdict(list))
        for r in ok:
            value = runs[r["run"]].values[axis]
            x = float(value) if numeric else categories.index(_text(value))
            groups[label(r)][x].append(r["ratio_last_first"])
        for name, points in sorted(groups.items()):
            xs = sorted(points)
            ys = [float(np.mean(points[x])) for x in xs]
            style = "o" if axis in spec.random else "o-"
            ax.plot(xs, ys, style, label=name, gid=f"ratio_{axis}_{name}")
        if categories:
            ax.set_xticks(range(len(categories)), categories)
        ax.set_xlabel(axis)
        ax.set_ylabel("RMS error, last trial / first trial")
        if ok and all(r["ratio_last_first"] > 0 for r in ok):
            ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        if groups:
            ax.legend(fontsize="small")
    title = f"{len(ok)} runs"
    if failed:
        title += f" ({failed} failed, not drawn)"
    fig.suptitle(title)
    if path is not None:
        save_figure(fig, path)
    return fig
