"""The command line: ``replearn run``, ``reproduce``, ``robots`` and ``controllers``."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from replearn.errors import ReplearnError, ReplearnWarning


def _gain(text: str) -> tuple[str, Any]:
    """``NAME=VALUE`` or ``NAME=V1,V2,...`` (numbers) or ``NAME=word``."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--gain takes NAME=VALUE (e.g. kp=100,50); got '{text}'")
    name, value = text.split("=", 1)
    parts = value.split(",")
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        return name.replace("-", "_"), value
    return name.replace("-", "_"), numbers[0] if len(numbers) == 1 else numbers


def _add_view_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", metavar="PATH", help="write the per-trial figures as JSON")
    p.add_argument("--plot", metavar="PATH", help="write figures (PNG or SVG by the suffix)")
    p.add_argument("--html", metavar="PATH", help="write a self-contained MeshCat animation")
    p.add_argument("--view", action="store_true", help="serve the animation on localhost")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(
        prog="replearn",
        description="Repetitive learning control of robot manipulators from any URDF.",
    )
    sub = parser.add_subparsers(dest="command")

    run = sub.add_parser("run", help="learn a motion trial after trial and show the error fall")
    run.add_argument(
        "robot",
        nargs="?",
        default=None,
        help="URDF path, robots/ name or example-robot-data name "
        "(default: the thesis ch. 4 two-link arm)",
    )
    run.add_argument("--controller", default=None, help="see `replearn controllers`")
    run.add_argument(
        "--trajectory", default="auto", help="auto, default, ch4, ch6, ch8 or ch10 (default: auto)"
    )
    run.add_argument("--trials", type=int, default=10)
    run.add_argument("--duration", type=float, default=None, help="s")
    run.add_argument("--dt", type=float, default=1e-3, help="sample time, s (default 0.001)")
    run.add_argument(
        "--model-error",
        type=float,
        default=0.2,
        help="relative error of the controller's model (default 0.2)",
    )
    run.add_argument(
        "--model",
        default=None,
        metavar="ROBOT",
        help="the controller's model as a robot of its own (e.g. two_link_ch8_nominal); "
        "replaces --model-error",
    )
    run.add_argument(
        "--payload",
        type=float,
        default=0.0,
        help="kg at the end effector of the true robot, unknown to the model",
    )
    run.add_argument(
        "--payload-variation",
        type=float,
        default=0.0,
        help="trial-to-trial payload change, fraction of the last body's mass",
    )
    run.add_argument(
        "--noise", action="store_true", help="5 %% position and 10 %% velocity sensor noise (ch. 8)"
    )
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--integrator", default="rk4", choices=["rk4", "euler"])
    run.add_argument(
        "--no-saturation",
        action="store_true",
        help="do not clip commands at the URDF's effort limits",
    )
    run.add_argument("--initial-error", type=float, default=0.0, help="rad on every joint")
    run.add_argument(
        "--stop-rms",
        type=float,
        default=None,
        help="stop once a trial's RMS error is below this (rad)",
    )
    run.add_argument(
        "--gain",
        type=_gain,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a controller option, e.g. --gain kp=100,50 --gain beta=0.5",
    )
    run.add_argument(
        "--lock",
        action="append",
        default=[],
        metavar="JOINT",
        help="hold a joint fixed (repeatable)",
    )
    run.add_argument(
        "--flexible", metavar="K[,J]", help="flexible joints: stiffness, motor inertia"
    )
    run.add_argument("--constraint", metavar="SURFACE", help="e.g. plane:z=0.30")
    run.add_argument("--wall", metavar="SURFACE", help="a compliant surface to press on (ch. 9)")
    run.add_argument("--force", type=float, default=None, help="desired contact force, N")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_view_options(run)

    rep = sub.add_parser("reproduce", help="run a thesis case study and check its claims")
    rep.add_argument("case", help="ch2, ch4, ch5, ch6, ch8, ch9 or ch10")
    rep.add_argument("--robot", default=None, help="run the case on another robot")
    rep.add_argument("--trials", type=int, default=None)
    rep.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_view_options(rep)

    sub.add_parser("robots", help="list the robots that can be loaded")
    sub.add_parser("controllers", help="list the controllers")
    return parser


class _ProgressBar:
    def __init__(self, label: str, quiet: bool) -> None:
        self.label, self.quiet = label, quiet
        self.tty = sys.stderr.isatty()

    def __call__(self, k: int, n: int, metrics: dict[str, float]) -> None:
        if self.quiet:
            return
        done = int(20 * k / n)
        line = (
            f"{self.label} [{'#' * done}{'.' * (20 - done)}] trial {k}/{n}  "
            f"RMS e {metrics['rms_error']:.3e}"
        )
        end = "\r" if self.tty and k < n else "\n"
        print(line, end=end, file=sys.stderr, flush=True)


def _show(history_or_case: Any, args: argparse.Namespace, robot: Any = None) -> None:
    """--plot, --html, --view for a History (or a CaseResult's runs)."""
    if not (args.plot or args.html or args.view):
        return
    from replearn.viz import show

    show(history_or_case, plot=args.plot, html=args.html, view=args.view)


def _cmd_run(args: argparse.Namespace) -> int:
    from replearn.api import DEFAULT_CONTROLLER, DEFAULT_ROBOT, run

    robot = args.robot or DEFAULT_ROBOT
    history = run(
        robot,
        controller=args.controller or DEFAULT_CONTROLLER,
        trajectory=args.trajectory,
        trials=args.trials,
        duration=args.duration,
        dt=args.dt,
        model_error=args.model_error,
        model=args.model,
        payload=args.payload,
        payload_variation=args.payload_variation,
        noise=args.noise,
        seed=args.seed,
        integrator=args.integrator,
        saturate=not args.no_saturation,
        initial_error=args.initial_error,
        stop_rms=args.stop_rms,
        gains=dict(args.gain),
        lock=tuple(args.lock),
        flexible=args.flexible,
        constraint=args.constraint,
        wall=args.wall,
        force=args.force,
        progress=_ProgressBar(str(robot), args.quiet),
    )
    print(
        f"{history.robot} ({history.dof} dof), controller {history.controller}, "
        f"{history.info.get('trajectory')} motion over {history.duration:g} s at dt "
        f"{history.dt:g} s, model {history.info.get('model')}"
    )
    print(history.table())
    if args.json:
        Path(args.json).write_text(json.dumps(history.to_dict(), indent=2))
    _show(history, args)
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from replearn.cases import case

    kwargs: dict[str, Any] = {"progress": _ProgressBar(args.case, args.quiet)}
    if args.robot:
        kwargs["robot"] = args.robot
    if args.trials:
        kwargs["trials"] = args.trials
    result = case(args.case)(**kwargs)
    print(result.report())
    if args.json:
        result.write_json(args.json)
    _show(result, args)
    return 0


def _cmd_robots() -> int:
    from replearn.loading import ARMS, shipped_robots
    from replearn.planar_arm import THESIS_ARMS

    print("shipped in robots/ (thesis arms):")
    for name in shipped_robots():
        note = THESIS_ARMS[name].note if name in THESIS_ARMS else ""
        print(f"  {name:<24} {note}")
    print("example-robot-data arms:")
    for name in ARMS:
        print(f"  {name}")
    print("or any URDF file path (a serial arm; a floating root is fixed to the world).")
    return 0


def _cmd_controllers() -> int:
    from replearn.controllers import controller_classes

    for name, cls in controller_classes().items():
        print(f"{name:<22} {cls.summary}")
    return 0


_COMMANDS = ("run", "reproduce", "robots", "controllers")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``replearn`` command; returns the exit status."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0] not in _COMMANDS and argv[0] not in ("-h", "--help")):
        argv = ["run", *argv]  # `replearn` alone, or `replearn panda ...`, is `replearn run`
    args = parser.parse_args(argv)
    command = args.command
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        return _dispatch(command, args)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A ReplearnWarning is advice to the user: one line, no source location."""
    if issubclass(category, ReplearnWarning):
        print(f"replearn: warning: {' '.join(str(message).split())}", file=sys.stderr)
    else:
        print(warnings.formatwarning(message, category, filename, lineno, line), file=sys.stderr)


def _dispatch(command: str, args: argparse.Namespace) -> int:
    try:
        if command == "run":
            return _cmd_run(args)
        if command == "reproduce":
            return _cmd_reproduce(args)
        if command == "robots":
            return _cmd_robots()
        return _cmd_controllers()
    except ReplearnError as exc:
        print(f"replearn: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
