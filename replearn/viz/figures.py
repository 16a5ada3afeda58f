"""Figures of a run (matplotlib, no pyplot state): what the thesis's figures show, for any robot.

:func:`plot_history` draws one summary figure of a History:

- the error per trial on a log scale (RMS and max |e|, and the force error where there is a
  force), as in the thesis's figs. 4.4 and 8.13;
- the command per trial, feedback against feedforward (RMS of each, N m), as in figs.
  8.21-8.22: learning moves the command from the feedback to the feedforward;
- the desired against the actual motion of every joint for chosen trials (by default the
  first and the last);
- the feedback and the feedforward over time (norm over the joints, N m) for those trials;
- the contact force against time for those trials, where there is a force (figs. 9.11-9.13).

Every line carries a ``gid`` naming what it plots (``"rms_error"``, ``"q_trial3_joint1"``,
``"feedback_trial3"``, ...), so a test or a script can read the data back. Long trials are
thinned to at most ``max_points`` samples per line (the figures stay small as SVG).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from replearn.errors import ReplearnError

#: file types :func:`save_figure` writes, by suffix.
FORMATS = (".png", ".svg")
MAX_POINTS = 2000


def save_figure(fig: Figure, path: str | Path, dpi: int = 120) -> Path:
    """Write a figure as PNG or SVG (by the suffix of ``path``); returns the path."""
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise ReplearnError(
            f"figures are written as PNG or SVG; '{path}' has neither suffix "
            "(use e.g. out.png or out.svg)."
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, format=path.suffix.lower()[1:])
    return path


def chosen_trials(history: Any, trials: Iterable[int] | None = None) -> list[Any]:
    """The kept Trials numbered ``trials`` (1 for the first); by default the first and the last.

    A History keeps the time series of its first, best and last trials unless it was run with
    ``keep='all'`` (:class:`replearn.runs.history.Keep`).
    """
    if len(history) == 0 or not history.trials:
        raise ReplearnError("the History has no trials to plot.")
    by_index = {t.index: t for t in history.trials}
    if trials is None:
        numbers = sorted({history.trials[0].index, history.trials[-1].index})
    else:
        numbers = list(trials)
    missing = [k for k in numbers if k not in by_index]
    if missing or not numbers:
        raise ReplearnError(
            f"no trial {missing or '(none given)'} kept in this run; its time series are those "
            f"of trials {', '.join(str(k) for k in by_index)} of {len(history)} (keep='all' "
            "keeps every trial)."
        )
    return [by_index[k] for k in numbers]


def _stride(n: int, max_points: int) -> int:
    return max(1, int(np.ceil(n / max_points)))


def plot_errors(history: Any, ax: Axes) -> Axes:
    """RMS and max |e| per trial on a log scale (rad, or m for prismatic joints)."""
    metrics = history.metrics()
    trials = [m["trial"] for m in metrics]
    for key, label, style in (
        ("rms_error", "RMS e", "o-"),
        ("max_abs_error", "max |e|", "s--"),
        ("rms_velocity_error", "RMS e'  (rad/s)", "^:"),
    ):
        values = [m[key] for m in metrics]
        (line,) = ax.plot(trials, values, style, label=label, markersize=4)
        line.set_gid(key)
    _per_trial_log_axes(ax, "error (rad)", "tracking error per trial")
    return ax


def plot_force_errors(history: Any, ax: Axes) -> Axes:
    """Mean and max |f - f_d| per trial on a log scale, N (thesis fig. 5.7)."""
    metrics = history.metrics()
    trials = [m["trial"] for m in metrics]
    for key, label, style in (
        ("mean_abs_force_error", "mean |f - f_d|", "o-"),
        ("max_abs_force_error", "max |f - f_d|", "s--"),
    ):
        if key in metrics[0]:
            (line,) = ax.plot(trials, [m[key] for m in metrics], style, label=label, ms=4)
            line.set_gid(key)
    _per_trial_log_axes(ax, "force error (N)", "force error per trial")
    return ax


def plot_command_share(history: Any, ax: Axes) -> Axes:
    """RMS of the feedback and of the feedforward command per trial, N m (figs. 8.21-8.22)."""
    summaries = [s for s in history.summaries if s.rms_feedback is not None]
    trials = [s.trial for s in summaries]
    fb = [s.rms_feedback for s in summaries]
    ff = [s.rms_feedforward for s in summaries]
    (line,) = ax.plot(trials, fb, "o-", label="feedback", ms=4)
    line.set_gid("rms_feedback")
    (line,) = ax.plot(trials, ff, "s-", label="feedforward", ms=4)
    line.set_gid("rms_feedforward")
    ax.set_xlabel("trial")
    ax.set_ylabel("RMS command (N m)")
    ax.set_title("feedback against feedforward")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    _integer_ticks(ax)
    return ax


def plot_joint(
    history: Any, trials: Sequence[Any], joint: int, ax: Axes, max_points: int = MAX_POINTS
) -> Axes:
    """Desired and actual position of one joint over time for the given Trials."""
    desired = trials[0].desired
    s = _stride(desired.t.size, max_points)
    (line,) = ax.plot(
        desired.t[::s], desired.q[::s, joint], "k--", lw=1.5, label="desired", zorder=3
    )
    line.set_gid(f"q_desired_joint{joint + 1}")
    for k, trial in enumerate(trials):
        (line,) = ax.plot(
            trial.t[::s],
            trial.q[::s, joint],
            lw=1.2,
            color=_trial_color(k, len(trials)),
            label=f"trial {trial.index}",
        )
        line.set_gid(f"q_trial{trial.index}_joint{joint + 1}")
    robot = getattr(history, "true_robot", None)
    name = robot.joint_names[joint] if robot is not None else f"joint {joint + 1}"
    ax.set_title(name, fontsize="medium")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("q (rad)")
    ax.grid(True, alpha=0.3)
    return ax


def plot_commands_over_time(trials: Sequence[Any], ax: Axes, max_points: int = MAX_POINTS) -> Axes:
    """|u_feedback(t)| and |u_feedforward(t)| (norms over the joints, N m) for the Trials."""
    for k, trial in enumerate(trials):
        t = trial.t[:-1]  # commands are held over the N steps
        s = _stride(t.size, max_points)
        color = _trial_color(k, len(trials))
        (line,) = ax.plot(
            t[::s], np.linalg.norm(trial.u_feedback, axis=1)[::s], "-", color=color,
            label=f"feedback, trial {trial.index}",
        )  # fmt: skip
        line.set_gid(f"feedback_trial{trial.index}")
        (line,) = ax.plot(
            t[::s], np.linalg.norm(trial.u_feedforward, axis=1)[::s], "--", color=color,
            label=f"feedforward, trial {trial.index}",
        )  # fmt: skip
        line.set_gid(f"feedforward_trial{trial.index}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|u| over the joints (N m)")
    ax.set_title("feedback (solid) and feedforward (dashed)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="x-small")
    return ax


def plot_force(trials: Sequence[Any], ax: Axes, max_points: int = MAX_POINTS) -> Axes:
    """Measured and desired contact force against time for the Trials that have one, N."""
    with_force = [t for t in trials if t.force is not None]
    if not with_force:
        raise ReplearnError("none of these trials has a contact force to plot.")
    fd = with_force[0].force_desired
    s = _stride(with_force[0].t.size, max_points)
    m = np.asarray(with_force[0].force).shape[1]
    if fd is not None:
        for c in range(m):
            (line,) = ax.plot(
                with_force[0].t[::s], fd[::s, c], "k--", lw=1.5,
                label="desired" if c == 0 else None,
            )  # fmt: skip
            line.set_gid(f"force_desired_{c + 1}")
    for k, trial in enumerate(with_force):
        for c in range(m):
            (line,) = ax.plot(
                trial.t[::s], trial.force[::s, c], color=_trial_color(k, len(with_force)),
                lw=1.2, label=f"trial {trial.index}" if c == 0 else None,
            )  # fmt: skip
            line.set_gid(f"force_trial{trial.index}_{c + 1}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("contact force (N)")
    ax.set_title("contact force")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return ax


def plot_history(
    history: Any,
    path: str | Path | None = None,
    *,
    trials: Iterable[int] | None = None,
    title: str | None = None,
    max_points: int = MAX_POINTS,
    dpi: int = 120,
) -> Figure:
    """One figure of a run: errors and commands per trial, joints, commands and force in time.

    Args:
        history: the run.
        path: write the figure here (``.png`` or ``.svg``); None to only return it.
        trials: trial numbers (1 for the first) whose time series are drawn, among the kept
            ones (:attr:`replearn.runs.history.History.trials`); by default the first and the
            last. The figures per trial are those of every trial.
        title: the figure's title; by default robot, controller and motion.
        max_points: at most this many samples per time-series line.
        dpi: resolution of a PNG.

    Returns:
        The matplotlib Figure (made without pyplot, so nothing stays open).
    """
    chosen = chosen_trials(history, trials)
    has_force = any(t.force is not None for t in history.trials)
    dof = chosen[0].q.shape[1]
    ncols = min(dof, 4)
    joint_rows = int(np.ceil(dof / ncols))
    fig = Figure(figsize=(12, 3.2 * (2 + joint_rows)), layout="constrained")
    top, middle, bottom = fig.subfigures(3, 1, height_ratios=[1, joint_rows, 1])  # type: ignore[misc]

    axes = top.subplots(1, 3 if has_force else 2)
    plot_errors(history, axes[0])
    plot_command_share(history, axes[1])
    if has_force:
        plot_force_errors(history, axes[2])

    joint_axes = np.atleast_1d(middle.subplots(joint_rows, ncols, squeeze=False)).ravel()
    for j in range(dof):
        plot_joint(history, chosen, j, joint_axes[j], max_points)
    for ax in joint_axes[dof:]:
        ax.set_visible(False)
    joint_axes[0].legend(fontsize="small")
    middle.suptitle("desired (dashed) and actual joint motion", fontsize="medium")

    axes = bottom.subplots(1, 2 if has_force else 1, squeeze=False).ravel()
    plot_commands_over_time(chosen, axes[0], max_points)
    if has_force:
        plot_force(chosen, axes[1], max_points)

    fig.suptitle(
        title
        or f"{history.robot}, {history.controller}: {len(history)} trials of "
        f"{history.duration:g} s ({history.resolved.trajectory})"
    )
    if path is not None:
        save_figure(fig, path, dpi)
    return fig


def plot_runs(
    runs: dict[str, Any],
    path: str | Path | None = None,
    *,
    key: str = "rms_error",
    title: str | None = None,
    dpi: int = 120,
) -> Figure:
    """One figure comparing runs: ``key`` per trial of each run on a log scale.

    Args:
        runs: name -> History (a CaseResult's ``runs``).
        path: write the figure here (``.png`` or ``.svg``); None to only return it.
        key: the per-trial figure to compare (a key of the trials' metrics).
        title: the figure's title.
        dpi: resolution of a PNG.
    """
    if not runs:
        raise ReplearnError("there are no runs to plot.")
    fig = Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.subplots()
    for name, history in runs.items():
        try:
            values = history.series(key)
        except KeyError as exc:
            raise ReplearnError(f"run '{name}' has no per-trial figure '{key}'.") from exc
        (line,) = ax.plot([s.trial for s in history.summaries], values, "o-", ms=4, label=name)
        line.set_gid(f"{key}:{name}")
    _per_trial_log_axes(ax, key.replace("_", " "), title)
    if path is not None:
        save_figure(fig, path, dpi)
    return fig


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _trial_color(k: int, n: int) -> tuple[float, float, float, float]:
    from matplotlib import colormaps

    return colormaps["plasma"](0.1 + 0.7 * (k / max(n - 1, 1)))


def _per_trial_log_axes(ax: Axes, ylabel: str, title: str | None) -> None:
    """A per-trial panel on a log scale: trial numbers on x, a light grid, the legend."""
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    _integer_ticks(ax)


def _integer_ticks(ax: Axes) -> None:
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
