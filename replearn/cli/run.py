"""``replearn run`` and ``replearn check``: learn a motion; predict whether it converges."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

from replearn.cli.parser import config_from_args
from replearn.cli.progress import ProgressBar, show_outputs
from replearn.errors import ReplearnWarning
from replearn.runs.history import History, RunInterrupted
from replearn.runs.outputs import check_output, write_atomically
from replearn.runs.simulate import DivergenceError

#: a trial whose commands sit at the effort limits for more than this share of its steps
#: is said to be saturated (a warning, and a mark in the table).
SATURATED_SHARE = 0.1


def _header(history: History) -> str:
    r = history.resolved
    line = (
        f"{r.robot} ({r.dof} dof), controller {r.controller}, {r.trajectory} motion over "
        f"{r.duration:g} s at dt {r.dt:g} s, model {r.model}"
    )
    locked = r.locked
    if locked:
        line += (
            f"; locked automatically: {', '.join(locked)} (a gripper's joints; "
            "--keep-gripper lets them move)"
        )
    return line


def _saturation_note(history: History) -> str | None:
    steps = round(history.duration / history.dt)
    hot = [
        (m["trial"], m["saturated_steps"])
        for m in history.metrics()
        if m["saturated_steps"] > SATURATED_SHARE * steps
    ]
    if not hot:
        return None
    worst = max(hot, key=lambda t: t[1])
    return (
        f"{len(hot)} of {len(history)} trials clipped at the effort limits in more than "
        f"{SATURATED_SHARE:.0%} of their {steps} steps (worst: trial {worst[0]}, {worst[1]} "
        "steps): the robot cannot follow this motion with these gains; lower the gains or "
        "slow the motion (--duration)."
    )


def _finish(history: History, args: argparse.Namespace, json_path: Path | None) -> None:
    print(_header(history))
    print(history.table())
    note = _saturation_note(history)
    if note:
        warnings.warn(note, ReplearnWarning, stacklevel=1)
    if json_path is not None:
        write_atomically(json_path, json.dumps(history.to_dict(), indent=2))


def run_command(args: argparse.Namespace) -> int:
    """``replearn run``: trial after trial, the table, and the files asked for."""
    from replearn.runs.api import execute

    config = config_from_args(args)
    json_path = check_output(args.json, "--json")
    check_output(args.plot, "--plot", (".png", ".svg"))
    check_output(args.html, "--html", (".html",))

    def save(history: History) -> None:
        if json_path is not None:
            write_atomically(json_path, json.dumps(history.to_dict(), indent=2))

    save_memory = check_output(args.save_memory, "--save-memory", (".npz",))
    export = check_output(args.export_feedforward, "--export-feedforward", (".csv",))
    try:
        with ProgressBar(config.robot, args.quiet) as progress:  # closed before what follows
            history = execute(
                config,
                progress=progress,
                on_trial=save,
                save_memory=save_memory,
                export_feedforward=export,
                on_check=print,
            )
    except RunInterrupted as exc:
        code, what = (143, "terminated") if exc.terminated else (130, "interrupted")
        _finish(exc.history, args, json_path)
        kept = f"; {len(exc.history)} finished trial(s) kept"
        kept += f" in {json_path}" if json_path else ""
        print(f"replearn: {what}{kept}.", file=sys.stderr)
        return code
    except DivergenceError as exc:
        if exc.history is not None and len(exc.history):
            _finish(exc.history, args, json_path)
        raise
    _finish(history, args, json_path)
    show_outputs(history, args)
    return 0


def check_command(args: argparse.Namespace) -> int:
    """``replearn check``: the trial model's prediction, one line per figure."""
    from replearn.runs.api import build
    from replearn.runs.check import check

    built = build(config_from_args(args))
    result = check(built.plant, built.law, built.trajectory, built.nominal, exact=args.exact)
    if not result.checkable:
        print(f"verdict: not checkable because {result.reason}")
        return 0
    print(f"per-trial contraction ||I - LG||: {result.norm:.6g}")
    print(f"spectral radius rho(I - LG): {result.radius:.6g}")
    print(f"verdict: {result.verdict}")
    print(result.report())
    return 0
