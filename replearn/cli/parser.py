"""The flags of every subcommand, generated from the run description's fields."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from typing import Any, NoReturn

from replearn.cli.flags import _default_text, _nonempty, add_field_option, positive_int
from replearn.cli.identify import add_identify_parser
from replearn.cli.learn import add_learn_parser
from replearn.cli.sweep import add_sweep_parser
from replearn.errors import ReplearnError


class Parser(argparse.ArgumentParser):
    """Argparse with one-line errors: what is wrong and where the help is."""

    def error(self, message: str) -> NoReturn:
        """Say ``message`` in one line and exit with status 2."""
        print(f"replearn: error: {message} (see `{self.prog} --help`)", file=sys.stderr)
        raise SystemExit(2)


# -- value types of the flags ----------------------------------------------------------------
def _gain(text: str) -> tuple[str, str]:
    """``NAME=VALUE``; the value is read by the law's options (numbers, lists, words)."""
    name, eq, value = text.partition("=")
    if not eq or not name.strip():
        raise argparse.ArgumentTypeError(f"--gain takes NAME=VALUE (e.g. kp=100,50); got '{text}'")
    if not value.strip():
        raise argparse.ArgumentTypeError(f"--gain {name.strip()}= needs a value (e.g. kp=100,50)")
    return name.strip().replace("-", "_"), value.strip()


# -- the parser ------------------------------------------------------------------------------
def add_view_options(p: argparse.ArgumentParser) -> None:
    """--json, --plot, --html, --view: what a run or a case writes and shows."""
    p.add_argument("--json", metavar="PATH", help="write the per-trial figures as JSON")
    p.add_argument("--plot", metavar="PATH", help="write figures (PNG or SVG by the suffix)")
    p.add_argument("--html", metavar="PATH", help="write a self-contained MeshCat animation")
    p.add_argument("--view", action="store_true", help="serve the animation on 127.0.0.1")


def add_run_options(run: argparse.ArgumentParser, outputs: bool = True) -> None:
    """Every RunConfig field as a flag (defaults from the config, so --config can be topped).

    ``outputs``: also the flags of what a run writes (:func:`add_output_options`); False for
    ``replearn check``, which refuses them (:func:`refuse_output_options`).
    """
    from replearn.runs.config import RunConfig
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
        add_field_option(run, f.name)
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
    if outputs:
        add_output_options(run)


def add_output_options(run: argparse.ArgumentParser) -> None:
    """What ``replearn run`` writes and shows: the memory, the feedforward, the views."""
    run.add_argument(
        "--save-memory",
        metavar="PATH",
        help="write the memory the best trial (lowest RMS error) ran on (NPZ, with this "
        "config; written again while the run runs, when a trial becomes the best); with "
        "--save-last the memory after the last trial",
    )
    run.add_argument(
        "--export-feedforward",
        metavar="FILE",
        help="write the best trial's feedforward torque (CSV: t and a column per joint; "
        "refused beyond the effort limits); with --save-last the next trial's",
    )
    run.add_argument(
        "--save-last",
        action="store_true",
        help="--save-memory and --export-feedforward write what the last trial leaves "
        "(to go on from it) rather than the best trial's",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    add_view_options(run)


class _WritesNoFiles(argparse.Action):
    """A flag of ``replearn run``'s outputs given to ``replearn check``: refused in one line."""

    def __call__(self, parser: argparse.ArgumentParser, *_: Any, **__: Any) -> None:
        parser.error(
            f"replearn check writes no files: drop {self.option_strings[0]} (it prints its "
            "prediction; `replearn run` writes the files)"
        )


#: the flags of what ``replearn run`` writes or shows, not offered by ``replearn check``.
OUTPUT_FLAGS = {
    "--json": True, "--plot": True, "--html": True, "--view": False, "--save-memory": True,
    "--export-feedforward": True, "--save-last": False,
}  # fmt: skip


def refuse_output_options(chk: argparse.ArgumentParser) -> None:
    """``replearn check`` does not offer the output flags: given, each is refused by name.

    ``--quiet`` is taken (and does nothing: the check runs no trials, so shows no progress).
    """
    chk.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)
    for flag, takes_value in OUTPUT_FLAGS.items():
        chk.add_argument(
            flag,
            action=_WritesNoFiles,
            nargs=1 if takes_value else 0,
            default=argparse.SUPPRESS,
            help=argparse.SUPPRESS,
        )


_NOT_CONFIG = {
    "command", "config", "quiet", "json", "plot", "html", "view", "save_memory",
    "export_feedforward", "save_last", "exact", "band", "corners",
}  # fmt: skip


def add_check_options(chk: argparse.ArgumentParser) -> None:
    """Every :class:`~replearn.runs.check.CheckOptions` field as a flag of ``replearn check``."""
    from replearn.runs.check import CheckOptions

    for f in dataclasses.fields(CheckOptions):
        if "kind" not in f.metadata:
            continue
        m = f.metadata

        def read(text: str, name: str = f.name) -> Any:
            try:
                value = CheckOptions.check_value(name, CheckOptions.parse(name, text))
                CheckOptions(**{name: value})  # the conditions between values (the band's)
            except ReplearnError as exc:
                raise argparse.ArgumentTypeError(str(exc).rstrip(".")) from None
            return value

        read.__name__ = m["kind"]
        chk.add_argument(
            f"--{f.name.replace('_', '-')}",
            default=f.default,
            type=read,
            metavar=f.name.upper(),
            help=f"{m['help']} (default: {_default_text(f)})",
        )


# -- run -------------------------------------------------------------------------------------
def config_from_args(args: argparse.Namespace) -> Any:
    """The RunConfig of ``replearn run``'s flags (on top of ``--config`` where given)."""
    from replearn.runs.config import RunConfig, load_config

    given = {k: v for k, v in vars(args).items() if k not in _NOT_CONFIG}
    base = load_config(args.config) if args.config else RunConfig()
    if "gain" in given:
        gains = dict(base.gains)
        gains.update(dict(given.pop("gain")))
        given["gains"] = gains
    if "lock" in given:
        given["lock"] = tuple(given["lock"])
    return base.with_changes(**given)


#: the subcommands and their one-line help, in the order ``replearn --help`` lists them.
COMMANDS = {
    "run": "learn a motion trial after trial and show the error fall (the default)",
    "check": "predict, before any trial, whether a law's gains converge on a robot",
    "reproduce": "run a thesis case study and check its claims",
    "robots": "list the robots that can be loaded",
    "controllers": "list the controllers, or one law's options",
    "equations": "where the code implements each thesis equation",
    "learn": "learn from one trial measured elsewhere: log + memory -> next feedforward",
    "identify": "fit a robot's inertial parameters and joint friction to its log -> a URDF",
    "sweep": "many runs of a spec in parallel (Dask), rows into a Parquet folder, resumable",
}


def build_parser(options: bool = True) -> argparse.ArgumentParser:
    """The argument parser of every subcommand.

    ``options`` False: the subcommands without their flags (``replearn --help`` and
    ``--version``, answered without importing the run description and the laws).
    """
    from replearn._version import __version__

    parser = Parser(
        prog="replearn",
        description="Repetitive learning control of robot manipulators from any URDF. "
        "A bare `replearn` (or `replearn ROBOT ...`) is `replearn run`.",
    )
    parser.add_argument("--version", action="version", version=f"replearn {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=Parser)
    if not options:
        for name, text in COMMANDS.items():
            sub.add_parser(name, help=text)
        return parser

    run = sub.add_parser("run", help=COMMANDS["run"])
    add_run_options(run)

    chk = sub.add_parser("check", help=COMMANDS["check"])
    add_run_options(chk, outputs=False)
    refuse_output_options(chk)
    chk.add_argument(
        "--exact", action="store_true", help="the lifted power iteration (slow) instead"
    )
    add_check_options(chk)

    rep = sub.add_parser("reproduce", help=COMMANDS["reproduce"])
    rep.add_argument("case", help="ch2, ch4, ch5, ch6, ch8, ch9 or ch10")
    rep.add_argument("--robot", default=None, help="run the case on another robot")
    rep.add_argument(
        "--trials", type=positive_int, default=None, help="trials (default: the case's)"
    )
    rep.add_argument("--quiet", action="store_true", help="no progress bar")
    add_view_options(rep)

    sub.add_parser("robots", help=COMMANDS["robots"])
    ctl = sub.add_parser("controllers", help=COMMANDS["controllers"])
    ctl.add_argument("name", nargs="?", help="a law: list its options, units and equations")
    ctl.add_argument("--plants", action="store_true", help="which law runs on which kind of plant")
    eqs = sub.add_parser("equations", help=COMMANDS["equations"])
    eqs.add_argument(
        "query",
        nargs="*",
        metavar="NUMBER",
        help="an equation (4.27 or (4.27)): its places; a law's name or a word of a source "
        "(norm-optimal, Amann): the law's source or equations and its class (default: all)",
    )
    eqs.add_argument("--markdown", action="store_true", help="the whole index as docs/equations.md")
    add_learn_parser(sub, COMMANDS["learn"])
    add_identify_parser(sub, COMMANDS["identify"])
    add_sweep_parser(sub, COMMANDS["sweep"])
    return parser
