"""The command line's entry point; one module per command beside it.

``replearn run``, ``check`` (:mod:`.run`), ``reproduce`` (:mod:`.reproduce`), ``learn``
(:mod:`.learn`), ``identify`` (:mod:`.identify`), ``sweep`` (:mod:`.sweep`), ``robots``,
``controllers``, ``equations`` (:mod:`.listing`); the flags of all of them in :mod:`.parser`.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import warnings
from collections.abc import Sequence
from typing import Any

from replearn.cli.identify import run_identify
from replearn.cli.learn import run_learn
from replearn.cli.listing import controllers_command, robots_command
from replearn.cli.parser import build_parser
from replearn.cli.reproduce import reproduce_command
from replearn.cli.run import check_command, run_command
from replearn.cli.sweep import run_sweep_command
from replearn.errors import ReplearnError, ReplearnWarning, Terminated

_COMMANDS = ("run", "check", "reproduce", "robots", "controllers", "learn", "identify", "sweep")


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
            return run_command(args)
        if command == "check":
            return check_command(args)
        if command == "reproduce":
            return reproduce_command(args)
        if command == "robots":
            return robots_command()
        if command == "learn":
            return run_learn(args)
        if command == "identify":
            return run_identify(args)
        if command == "sweep":
            return run_sweep_command(args)
        return controllers_command(args)
    except ReplearnError as exc:
        print(f"replearn: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2


__all__ = ["build_parser", "main"]
