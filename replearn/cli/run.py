"""``replearn run`` and ``replearn check``: learn a motion; predict whether it converges."""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

from replearn.cli.parser import config_from_args
from replearn.cli.progress import ProgressBar, show_outputs
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.runs.config import RunConfig
from replearn.runs.history import FEEDBACK_SHARE, History, RunInterrupted, RunStatus
from replearn.runs.outputs import (
    Every,
    OutputError,
    check_output,
    reason,
    refuse_clashes,
    write_atomically,
)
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
    if r.differences:
        line += f"; true robot and loop: {', '.join(r.differences)}"
    if r.plant_notes:
        line += f"; plant: {r.plant_notes}"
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


def _finish(history: History, args: argparse.Namespace, json_path: Path | None) -> list[str]:
    """Print the header and the table, write --json; returns what could not be written."""
    print(_header(history))
    print(history.table())
    print(FEEDBACK_SHARE)
    note = _saturation_note(history)
    if note:
        warnings.warn(note, ReplearnWarning, stacklevel=1)
    if json_path is not None:
        try:
            write_atomically(json_path, json.dumps(history.to_dict(), indent=2))
        except OSError as exc:
            return [f"--json {json_path} ({reason(exc)})"]
    return []


def _closing(history: History, args: argparse.Namespace) -> str:
    """The run's last line: what was learnt (last / first RMS error, the best) and saved."""
    runs = history.summaries
    unit = history.resolved.unit
    first, last = runs[0], runs[-1]
    best = min(runs, key=lambda s: s.rms_error)
    if len(runs) == 1:
        line = f"one trial, RMS e {first.rms_error:.3e} {unit}: nothing learnt yet (--trials N)"
    else:
        ratio = last.rms_error / first.rms_error if first.rms_error > 0 else float("nan")
        line = (
            f"learnt: RMS e trial {last.trial} / trial 1 = {ratio:.3g} ({first.rms_error:.3e} "
            f"-> {last.rms_error:.3e} {unit}); best: trial {best.trial} ({best.rms_error:.3e})"
        )
    config = history.config
    if history.status is RunStatus.STOPPED and config is not None and config.stop_rms is not None:
        line += (
            f"; stopped after trial {last.trial} of {config.trials}: its RMS e is below "
            f"--stop-rms {config.stop_rms:g}"
        )
    of = (
        f" trial {history.memory_for} "
        + ("would start from" if args.save_last else "ran on")
        if history.memory_for is not None
        else ""
    )
    saved = [
        f"{path} ({what})"
        for path, what in (
            (args.json, "the trials"),
            (args.save_memory, f"the memory{of}"),
            (args.export_feedforward, f"the feedforward{of}"),
            (args.plot, "the figures"),
            (args.html, "the trials to replay"),
        )
        if path
    ]
    return f"{line}; saved: {', '.join(saved) if saved else 'nothing (--json PATH keeps it)'}."


def _outputs(args: argparse.Namespace) -> dict[str, str | None]:
    return {
        "--json": args.json,
        "--plot": args.plot,
        "--html": args.html,
        "--save-memory": args.save_memory,
        "--export-feedforward": args.export_feedforward,
    }


def run_command(args: argparse.Namespace) -> int:
    """``replearn run``: trial after trial, the table, and the files asked for.

    Every output is checked before the first trial: not an input of the run (the config,
    the motion, the memory, a URDF; the same file by name, link or inode), not another
    output, and writable. One that still cannot be written at the end is said in one line
    after the table (exit 2); the trials are kept.
    """
    from replearn.runs.api import execute

    config = config_from_args(args)
    refuse_clashes(_outputs(args), {"--config": args.config, **config.input_files()})
    json_path = check_output(args.json, "--json")
    check_output(args.plot, "--plot", (".png", ".svg"))
    check_output(args.html, "--html", (".html",))

    every = Every()  # while it runs, --json is written every few seconds, not every trial

    def save(history: History) -> None:
        if json_path is not None and every.ready():
            started = time.monotonic()
            try:
                write_atomically(json_path, json.dumps(history.to_dict(), indent=2))
            except OSError:  # the run goes on; written again at the end, and said then
                pass
            every.done(started)

    save_memory = check_output(args.save_memory, "--save-memory", (".npz",))
    export = check_output(args.export_feedforward, "--export-feedforward", (".csv",))
    failed: list[str] = []
    try:
        with ProgressBar(config.robot, args.quiet) as progress:  # closed before what follows
            history = execute(
                config,
                progress=progress,
                on_trial=save,
                save_memory=save_memory,
                export_feedforward=export,
                save_last=args.save_last,
                on_check=print,
            )
    except RunInterrupted as exc:
        code, what = (143, "terminated") if exc.terminated else (130, "interrupted")
        lost = _finish(exc.history, args, json_path)
        kept = f"; {len(exc.history)} finished trial(s) kept"
        kept += f" in {json_path}" if json_path and not lost else ""
        kept += f" (could not write {lost[0]})" if lost else ""
        memory = [p for p in (args.save_memory, args.export_feedforward) if p]
        unwritten = getattr(exc, "unwritten", [])
        if memory and exc.history.memory_for is not None and not unwritten:
            kept += (
                f"; {' and '.join(memory)}: the memory trial {exc.history.memory_for} ran on "
                "(the best)"
            )
        elif unwritten:
            kept += f"; could not write {' or '.join(unwritten)}"
        print(f"replearn: {what}{kept}.", file=sys.stderr)
        return code
    except OutputError as exc:  # the trials ran; an output at the end could not be written
        history, failed = exc.history, list(exc.failed)
    except ReplearnError as exc:  # a divergence, or a writer's refusal: the finished trials
        partial = getattr(exc, "history", None)
        if partial is not None and len(partial):
            lost = _finish(partial, args, json_path) + getattr(exc, "unwritten", [])
            if lost:
                raise ReplearnError(f"{exc} (and could not write {lost[0]})") from None
            memory = [p for p in (args.save_memory, args.export_feedforward) if p]
            if isinstance(exc, DivergenceError) and memory and partial.memory_for is not None:
                raise ReplearnError(
                    f"{str(exc).rstrip('.')}; {' and '.join(memory)}: the memory trial "
                    f"{partial.memory_for} ran on (the best)."
                ) from None
        raise
    failed = _finish(history, args, json_path) + failed
    try:
        show_outputs(history, args)
    except OSError as exc:
        failed.append(f"--plot/--html ({reason(exc)})")
    if failed:
        kept = f" (the {len(history)} trial(s) are in the table above"
        kept += f" and in {json_path})" if json_path and not failed[0].startswith("--json") else ")"
        print(
            f"replearn: error: could not write {'; '.join(failed)}{kept}; give a writable path.",
            file=sys.stderr,
        )
        return 2
    if len(history):
        print(_closing(history, args))
    return 0


def check_command(args: argparse.Namespace) -> int:
    """``replearn check``: the trial model's prediction, one line per figure."""
    from replearn.runs.api import build
    from replearn.runs.check import CheckOptions, check, robust_check

    config = config_from_args(args)
    built = build(config)
    result = check(built.plant, built.law, built.told.trajectory, built.nominal, exact=args.exact)
    if not result.checkable:
        print(f"verdict: not checkable because {result.reason}")
        return 0
    print(f"per-trial contraction ||I - LG||: {result.norm:.6g}")
    print(f"spectral radius rho(I - LG): {result.radius:.6g}")
    print(f"verdict: {result.verdict}")
    print(result.report())
    unseen = _unseen_by_the_check(config)
    if unseen:
        print(
            f"not in this prediction: {', '.join(unseen)} (the check sees the nominal model, "
            "no loop delay, no friction); a few trials of `replearn run` show them."
        )
    options = CheckOptions(band=args.band, corners=args.corners)
    if options.band_limits != (1.0, 1.0):
        band = robust_check(
            built.plant, built.law, built.told.trajectory, built.nominal, options, exact=args.exact
        )
        print(band.report())
    return 0


#: the true robot's and the loop's differences that the trial model of the check leaves out.
_UNSEEN = (
    "perturb",
    "tool",
    "remove_tool",
    "joint_friction",
    "armature",
    "measure_delay",
    "command_delay",
    "encoder_resolution",
    "payload",
    "payload_variation",
    "friction",
)


def _unseen_by_the_check(config: RunConfig) -> list[str]:
    """The flags of ``config`` (``--name value``) off their defaults that the check leaves out."""
    default = RunConfig()
    out = []
    for name in _UNSEEN:
        value = getattr(config, name)
        if value != getattr(default, name):
            flag = "--" + name.replace("_", "-")
            out.append(flag if isinstance(value, bool) else f"{flag} {value}")
    return out
