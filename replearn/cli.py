"""The command line: ``replearn run``, ``check``, ``reproduce``, ``robots``, ``controllers``.

A bare ``replearn`` (or ``replearn ROBOT ...``) is ``replearn run``. ``run``'s flags are
read from :class:`replearn.config.RunConfig`'s fields; a run writes its JSON after every
finished trial, and an interrupt (Ctrl-C: exit 130, SIGTERM: 143) or a divergence still ends
with the table and the file of the finished trials.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from replearn.errors import ReplearnError, ReplearnWarning, Terminated
from replearn.flags import positive_int
from replearn.offline import add_learn_parser, run_learn
from replearn.outputs import check_output, write_atomically
from replearn.sweep.command import add_sweep_parser, run_sweep_command

#: a trial whose commands sit at the effort limits for more than this share of its steps
#: is said to be saturated (a warning, and a mark in the table).
SATURATED_SHARE = 0.1


class _Parser(argparse.ArgumentParser):
    """Argparse with one-line errors: what is wrong and where the help is."""

    def error(self, message: str) -> NoReturn:
        print(f"replearn: error: {message} (see `{self.prog} --help`)", file=sys.stderr)
        raise SystemExit(2)


# -- value types of the flags ----------------------------------------------------------------
def _field_type(f: dataclasses.Field) -> Any:
    """An argparse ``type`` that reads a RunConfig field's text and checks it right away."""
    from replearn.config import RunConfig

    def read(text: str) -> Any:
        try:
            value = RunConfig.check_value(f.name, RunConfig.parse(f.name, text))
        except ReplearnError as exc:
            raise argparse.ArgumentTypeError(str(exc).rstrip(".")) from None
        return value

    read.__name__ = f.metadata["kind"]
    return read


def _nonempty(what: str) -> Any:
    def read(text: str) -> str:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"{what} is empty")
        return text

    read.__name__ = what
    return read


def _gain(text: str) -> tuple[str, str]:
    """``NAME=VALUE``; the value is read by the law's options (numbers, lists, words)."""
    name, eq, value = text.partition("=")
    if not eq or not name.strip():
        raise argparse.ArgumentTypeError(f"--gain takes NAME=VALUE (e.g. kp=100,50); got '{text}'")
    if not value.strip():
        raise argparse.ArgumentTypeError(f"--gain {name.strip()}= needs a value (e.g. kp=100,50)")
    return name.strip().replace("-", "_"), value.strip()


# -- the parser ------------------------------------------------------------------------------
def _add_view_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", metavar="PATH", help="write the per-trial figures as JSON")
    p.add_argument("--plot", metavar="PATH", help="write figures (PNG or SVG by the suffix)")
    p.add_argument("--html", metavar="PATH", help="write a self-contained MeshCat animation")
    p.add_argument("--view", action="store_true", help="serve the animation on 127.0.0.1")


def _default_text(f: dataclasses.Field) -> str:
    m = f.metadata
    if f.default is None:
        return m.get("auto") or "none"
    if isinstance(f.default, bool):
        return "on" if f.default else "off"
    return f"{f.default:g}" if isinstance(f.default, float) else str(f.default)


def _add_run_options(run: argparse.ArgumentParser) -> None:
    """Every RunConfig field as a flag (defaults from the config, so --config can be topped)."""
    from replearn.config import RunConfig
    from replearn.scenarios.grammar import FLEXIBLE_FORMS, SURFACE_FORMS, WALL_SYNTAX

    S = argparse.SUPPRESS
    run.add_argument(
        "robot",
        nargs="?",
        default=S,
        type=_nonempty("the robot"),
        help="URDF path, thesis arm or example-robot-data name (default: two_link_ch4, the "
        "thesis ch. 4 two-link arm; `replearn robots` lists them)",
    )
    run.add_argument(
        "--config",
        metavar="FILE",
        help="a run description (.toml or .json; a result JSON runs its config again); "
        "flags given beside it change it",
    )
    special = {"robot", "noise", "saturate", "lock_gripper", "lock", "gains", "plant", "friction"}
    for f in dataclasses.fields(RunConfig):
        if f.name in special or "kind" not in f.metadata:
            continue
        m = f.metadata
        unit = f" ({m['unit']})" if m["unit"] else ""
        choices = f"; one of {', '.join(m['choices'])}" if m["choices"] else ""
        aliases = ["--plant"] if f.name == "simulator" else []  # --plant mujoco
        run.add_argument(
            f"--{f.name.replace('_', '-')}",
            *aliases,
            default=S,
            type=_nonempty(f"--{f.name}") if m["kind"] == "word" else _field_type(f),
            metavar=f.name.upper(),
            help=f"{m['help']}{unit}{choices} (default: {_default_text(f)})",
        )
    run.add_argument(
        "--noise",
        action="store_true",
        default=S,
        help="5 %% position and 10 %% velocity sensor noise (ch. 8) (default: off)",
    )
    run.add_argument(
        "--no-saturation",
        dest="saturate",
        action="store_false",
        default=S,
        help="do not clip commands at the URDF's effort limits (default: clip)",
    )
    run.add_argument(
        "--keep-gripper",
        dest="lock_gripper",
        action="store_false",
        default=S,
        help="let the joints named 'finger' or 'gripper' move (default: locked, and said)",
    )
    run.add_argument(
        "--gain",
        type=_gain,
        action="append",
        default=S,
        metavar="NAME=VALUE",
        help="a controller option, e.g. --gain kp=100,50 --gain beta=0.5 "
        "(`replearn controllers NAME` lists them with units and defaults)",
    )
    run.add_argument(
        "--lock",
        action="append",
        default=S,
        type=_nonempty("--lock"),
        metavar="JOINT",
        help="hold a joint fixed (repeatable)",
    )
    pct = lambda s: s.replace("%", "%%")  # noqa: E731
    run.add_argument(
        "--flexible",
        metavar="K[,J[,D]]",
        default=S,
        help="flexible joints: " + pct("; ".join(FLEXIBLE_FORMS)),
    )
    run.add_argument(
        "--constraint",
        metavar="SURFACE",
        default=S,
        help="the end effector stays on a surface: " + pct("; ".join(SURFACE_FORMS)),
    )
    run.add_argument(
        "--wall",
        metavar="PLANE",
        default=S,
        help="a compliant surface to press on (ch. 9). " + pct(WALL_SYNTAX),
    )
    run.add_argument(
        "--force",
        type=float,
        default=S,
        metavar="N",
        help="desired contact force with --constraint or --wall, N (default: 0 on a "
        "constraint, 10 on a wall)",
    )
    run.add_argument(
        "--friction",
        action="store_true",
        default=S,
        help="the rigid plant gets the URDF's joint damping and Coulomb friction (default: off)",
    )
    run.add_argument(
        "--save-memory",
        metavar="PATH",
        help="after the last trial, write what the law learnt (NPZ, with this config)",
    )
    run.add_argument(
        "--export-feedforward",
        metavar="FILE",
        help="write the next trial's feedforward torque (CSV: t and a column per joint)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_view_options(run)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    from replearn import __version__

    parser = _Parser(
        prog="replearn",
        description="Repetitive learning control of robot manipulators from any URDF. "
        "A bare `replearn` (or `replearn ROBOT ...`) is `replearn run`.",
    )
    parser.add_argument("--version", action="version", version=f"replearn {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)

    run = sub.add_parser(
        "run", help="learn a motion trial after trial and show the error fall (the default)"
    )
    _add_run_options(run)

    chk = sub.add_parser(
        "check", help="predict, before any trial, whether a law's gains converge on a robot"
    )
    _add_run_options(chk)
    chk.add_argument(
        "--exact", action="store_true", help="the lifted power iteration (slow) instead"
    )

    rep = sub.add_parser("reproduce", help="run a thesis case study and check its claims")
    rep.add_argument("case", help="ch2, ch4, ch5, ch6, ch8, ch9 or ch10")
    rep.add_argument("--robot", default=None, help="run the case on another robot")
    rep.add_argument(
        "--trials", type=positive_int, default=None, help="trials (default: the case's)"
    )
    rep.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_view_options(rep)

    sub.add_parser("robots", help="list the robots that can be loaded")
    ctl = sub.add_parser("controllers", help="list the controllers, or one law's options")
    ctl.add_argument("name", nargs="?", help="a law: list its options, units and equations")
    ctl.add_argument("--plants", action="store_true", help="which law runs on which kind of plant")
    add_learn_parser(sub)
    add_sweep_parser(sub)
    return parser


# -- progress, output files ------------------------------------------------------------------
class _ProgressBar:
    """A tqdm bar over the trials on stderr, the last trial's RMS error beside it.

    Called after each trial with (trial, trials, its figures); a case of several runs (``replearn
    reproduce``) gets a bar per run (``numbered``: "ch2, run 2"). Used as a context manager,
    so the bar is closed (its line ended) before a table, an error or ``replearn:
    interrupted`` is printed. ``quiet``: no bar.
    """

    #: tqdm's default layout with "trial k/n" (what the tests and a reader look for).
    FORMAT = (
        "{desc}: {percentage:3.0f}%|{bar}| trial {n_fmt}/{total_fmt} "
        "[{elapsed}<{remaining}, {rate_fmt}{postfix}]"
    )

    def __init__(self, label: str, quiet: bool, numbered: bool = False) -> None:
        self.label, self.quiet, self.numbered = label, quiet, numbered
        self.runs = 0
        self.bar: Any = None

    def __call__(self, k: int, n: int, metrics: dict[str, float]) -> None:
        if self.quiet:
            return
        if self.bar is not None and (k <= self.bar.n or n != self.bar.total):
            self.close()  # the next run of a case
        if self.bar is None:
            from tqdm import tqdm

            self.runs += 1
            desc = f"{self.label}, run {self.runs}" if self.numbered else self.label
            # Made after the first trial, which it counts as done before its clock starts
            # (tqdm's rate and time left are of the trials it saw).
            self.bar = tqdm(
                total=n,
                initial=k,
                desc=desc,
                unit="trial",
                file=sys.stderr,
                dynamic_ncols=True,
                bar_format=self.FORMAT,
                postfix=f"RMS e {metrics['rms_error']:.3e}",
            )
        else:
            self.bar.set_postfix_str(f"RMS e {metrics['rms_error']:.3e}", refresh=False)
            self.bar.update(k - self.bar.n)
        if k >= n:
            self.close()

    def close(self) -> None:
        """End the bar's line (where it stands: a run stopped early keeps its count)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def __enter__(self) -> _ProgressBar:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _show(history_or_case: Any, args: argparse.Namespace) -> None:
    """--plot, --html, --view for a History (or a CaseResult's runs).

    Everything is written by then, so Ctrl-C while the live view serves just stops it.
    """
    if not (args.plot or args.html or args.view):
        return
    from replearn.viz import show

    try:
        show(history_or_case, plot=args.plot, html=args.html, view=args.view)
    except KeyboardInterrupt:
        if not args.view:
            raise


# -- run -------------------------------------------------------------------------------------
def config_from_args(args: argparse.Namespace) -> Any:
    """The RunConfig of ``replearn run``'s flags (on top of ``--config`` where given)."""
    from replearn.config import RunConfig, load_config

    given = {k: v for k, v in vars(args).items() if k not in _NOT_CONFIG}
    base = load_config(args.config) if args.config else RunConfig()
    if "gain" in given:
        gains = dict(base.gains)
        gains.update(dict(given.pop("gain")))
        given["gains"] = gains
    if "lock" in given:
        given["lock"] = tuple(given["lock"])
    return base.with_changes(**given)


_NOT_CONFIG = {
    "command", "config", "quiet", "json", "plot", "html", "view", "save_memory",
    "export_feedforward", "exact",
}  # fmt: skip


def _header(history: Any) -> str:
    robot = history.true_robot
    line = (
        f"{history.robot} ({history.dof} dof), controller {history.controller}, "
        f"{history.info.get('trajectory')} motion over {history.duration:g} s at dt "
        f"{history.dt:g} s, model {history.info.get('model')}"
    )
    locked = tuple(getattr(robot, "auto_locked", ()) or ())
    if locked:
        line += (
            f"; locked automatically: {', '.join(locked)} (a gripper's joints; "
            "--keep-gripper lets them move)"
        )
    return line


def _saturation_note(history: Any) -> str | None:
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


def _finish(history: Any, args: argparse.Namespace, json_path: Path | None) -> None:
    print(_header(history))
    print(history.table())
    note = _saturation_note(history)
    if note:
        warnings.warn(note, ReplearnWarning, stacklevel=1)
    if json_path is not None:
        write_atomically(json_path, json.dumps(history.to_dict(), indent=2))


def _cmd_run(args: argparse.Namespace) -> int:
    from replearn.api import execute

    config = config_from_args(args)
    json_path = check_output(args.json, "--json")
    check_output(args.plot, "--plot", (".png", ".svg"))
    check_output(args.html, "--html", (".html",))

    def save(history: Any) -> None:
        if json_path is not None:
            write_atomically(json_path, json.dumps(history.to_dict(), indent=2))

    save_memory = check_output(args.save_memory, "--save-memory", (".npz",))
    export = check_output(args.export_feedforward, "--export-feedforward", (".csv",))
    try:
        with _ProgressBar(config.robot, args.quiet) as progress:  # closed before what follows
            history = execute(
                config,
                progress=progress,
                on_trial=save,
                save_memory=save_memory,
                export_feedforward=export,
                on_check=print,
            )
    except KeyboardInterrupt as exc:
        history = getattr(exc, "history", None)
        code, what = (143, "terminated") if isinstance(exc, Terminated) else (130, "interrupted")
        if history is not None:
            history.config = history.config or config
            _finish(history, args, json_path)
            kept = f"; {len(history)} finished trial(s) kept"
            kept += f" in {json_path}" if json_path else ""
        else:
            kept = ""
        print(f"replearn: {what}{kept}.", file=sys.stderr)
        return code
    except ReplearnError as exc:
        history = getattr(exc, "history", None)
        if history is not None and len(history):
            history.config = history.config or config
            _finish(history, args, json_path)
        raise
    _finish(history, args, json_path)
    _show(history, args)
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    """``replearn check``: the trial model's prediction, one line per figure."""
    from replearn.api import build
    from replearn.check import check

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


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from replearn.cases import case

    json_path = check_output(args.json, "--json")
    check_output(args.plot, "--plot", (".png", ".svg"))
    check_output(args.html, "--html", (".html",))
    kwargs: dict[str, Any] = {}
    if args.robot is not None:
        if not args.robot.strip():
            raise ReplearnError("--robot is empty; give a robot name or a URDF path.")
        kwargs["robot"] = args.robot
    if args.trials is not None:
        kwargs["trials"] = args.trials
    with _ProgressBar(args.case, args.quiet, numbered=True) as progress:
        result = case(args.case)(progress=progress, **kwargs)
    print(result.report())
    if json_path is not None:
        result.write_json(json_path)
    _show(result, args)
    return 0


def _cmd_robots() -> int:
    from replearn.loading import ARMS, shipped_robots
    from replearn.planar_arm import THESIS_ARMS

    print("thesis arms (shipped with replearn):")
    for name in shipped_robots():
        note = THESIS_ARMS[name].note if name in THESIS_ARMS else ""
        print(f"  {name:<24} {note}")
    print("example-robot-data arms:")
    for name in ARMS:
        print(f"  {name}")
    print("or any URDF file path (a serial arm; a floating root is fixed to the world).")
    return 0


def _cmd_controllers(args: argparse.Namespace) -> int:
    from replearn.controllers import controller_classes
    from replearn.controllers.matrix import plant_matrix

    classes = controller_classes()
    if args.plants:
        print(plant_matrix())
        return 0
    if args.name is None:
        for name, cls in classes.items():
            print(f"{name:<22} {cls.summary}")
        return 0
    from replearn.controllers.registry import controller_class

    cls = controller_class(args.name)
    print(f"{cls.name}: {cls.summary}")
    if cls.equations:
        print(f"equations: {' '.join(cls.equations)}")
    print(f"plants: {', '.join(p.__name__ for p in cls.plants)}")
    rows = cls.Options.describe()
    if not rows:
        print("options: none")
        return 0
    print("options (--gain NAME=VALUE):")
    for r in rows:
        unit = f" [{r.unit}]" if r.unit else ""
        eq = f" {r.equation}" if r.equation else ""
        print(f"  {r.name:<20} {r.kind:<14} default {r.default}{unit}{eq}  {r.help}")
    return 0


_COMMANDS = ("run", "check", "reproduce", "robots", "controllers", "learn", "sweep")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``replearn`` command; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0] not in _COMMANDS and argv[0] not in ("-h", "--help", "--version")):
        argv = ["run", *argv]  # `replearn` alone, or `replearn panda ...`, is `replearn run`
    previous = signal.getsignal(signal.SIGTERM)

    def terminate(signum: int, frame: Any) -> None:
        raise Terminated()

    try:
        signal.signal(signal.SIGTERM, terminate)
    except ValueError:  # not the main thread (a test calling main): leave SIGTERM alone
        previous = None
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version, or a bad flag (said in one line)
            return exc.code if isinstance(exc.code, int) else 2
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            return _dispatch(args.command, args)
    except BrokenPipeError:
        # `replearn ... | head`: the reader left; end quietly, as a shell tool does.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except KeyboardInterrupt as exc:  # before or after the trials: nothing to keep
        code = 143 if isinstance(exc, Terminated) else 130
        print(f"replearn: {'terminated' if code == 143 else 'interrupted'}.", file=sys.stderr)
        return code
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A ReplearnWarning is advice to the user: one line, no source location."""
    from tqdm import tqdm

    if issubclass(category, ReplearnWarning):
        text = f"replearn: warning: {' '.join(str(message).split())}"
    else:
        text = warnings.formatwarning(message, category, filename, lineno, line)
    tqdm.write(text, file=sys.stderr)  # on a line of its own, above a progress bar


def _dispatch(command: str, args: argparse.Namespace) -> int:
    try:
        if command == "run":
            return _cmd_run(args)
        if command == "check":
            return _cmd_check(args)
        if command == "reproduce":
            return _cmd_reproduce(args)
        if command == "robots":
            return _cmd_robots()
        if command == "learn":
            return run_learn(args)
        if command == "sweep":
            return run_sweep_command(args)
        return _cmd_controllers(args)
    except ReplearnError as exc:
        print(f"replearn: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
