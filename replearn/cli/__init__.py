"""The command line's entry point; one module per command beside it.

``replearn run``, ``check`` (:mod:`.run`), ``reproduce`` (:mod:`.reproduce`), ``learn``
(:mod:`.learn`), ``identify`` (:mod:`.identify`), ``sweep`` (:mod:`.sweep`), ``robots``,
``controllers``, ``equations`` (:mod:`.listing`); the flags of all of them in :mod:`.parser`.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import warnings
from collections.abc import Sequence
from typing import Any

from replearn.cli.parser import COMMANDS, build_parser
from replearn.errors import ReplearnError, ReplearnWarning, Terminated

_COMMANDS = tuple(COMMANDS)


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
        parser = build_parser(options=argv[0] not in ("-h", "--help", "--version"))
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version, or a bad flag (said in one line)
            return exc.code if isinstance(exc.code, int) else 2
        with warnings.catch_warnings():
            _SHOWN.clear()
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


#: the ReplearnWarning lines shown by this command (the same advice is said once).
_SHOWN: set[str] = set()


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A ReplearnWarning is advice to the user: one line, no source location, said once."""
    from tqdm import tqdm

    if issubclass(category, ReplearnWarning):
        text = f"replearn: warning: {' '.join(str(message).split())}"
        if text in _SHOWN:
            return
        _SHOWN.add(text)
    else:
        text = warnings.formatwarning(message, category, filename, lineno, line)
    tqdm.write(text, file=sys.stderr)  # on a line of its own, above a progress bar


#: command -> (module, function): imported when the command runs, so that --version,
#: --help and a bad flag are answered without loading the dynamics and the laws.
_HANDLERS = {
    "run": ("replearn.cli.run", "run_command"),
    "check": ("replearn.cli.run", "check_command"),
    "reproduce": ("replearn.cli.reproduce", "reproduce_command"),
    "robots": ("replearn.cli.listing", "robots_command"),
    "equations": ("replearn.cli.listing", "equations_command"),
    "learn": ("replearn.cli.learn", "run_learn"),
    "identify": ("replearn.cli.identify", "run_identify"),
    "sweep": ("replearn.cli.sweep", "run_sweep_command"),
    "controllers": ("replearn.cli.listing", "controllers_command"),
}


def _dispatch(command: str, args: argparse.Namespace) -> int:
    try:
        module, function = _HANDLERS[command]
        handler = getattr(importlib.import_module(module), function)
        return int(handler() if command == "robots" else handler(args))
    except ReplearnError as exc:
        print(f"replearn: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2


__all__ = ["build_parser", "main"]
