"""Output files: paths made ready before a run, never an input, and written whole or not at all."""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from replearn.errors import ReplearnError
from replearn.fileio import write_atomically

__all__ = [
    "WRITE_EVERY_S",
    "Every",
    "OutputError",
    "check_output",
    "reason",
    "refuse_clashes",
    "same_file",
    "write_atomically",
]


#: the least wall time between two writes of a run's files while it runs, s (--json, the best
#: memory and feedforward); each is also written at the end and on an interrupt.
WRITE_EVERY_S = 2.0


class Every:
    """At most one write per ``seconds`` of wall time (the first one at once).

    ``ready()`` says whether a write is due, ``done(started)`` marks one made (begun at
    ``started``, :func:`time.monotonic`). A write that takes long spaces the next ones to ten
    times its own time, so writing takes at most about a tenth of the run's wall time: what a
    run writes while it runs costs a bounded share of it, not a growing amount per trial.
    """

    def __init__(self, seconds: float = WRITE_EVERY_S) -> None:
        self.seconds = seconds
        self._last: float | None = None
        self._cost = 0.0

    def ready(self) -> bool:
        """Whether the wait since the last write is over (or no write was made)."""
        if self._last is None:
            return True
        return time.monotonic() - self._last >= max(self.seconds, 10.0 * self._cost)

    def done(self, started: float | None = None) -> None:
        """A write was made now (begun at ``started``: its time spaces the next ones)."""
        self._last = time.monotonic()
        self._cost = 0.0 if started is None else max(self._last - started, 0.0)


class OutputError(ReplearnError):
    """An output that could not be written after the trials ran.

    ``history`` holds the finished run (the command line prints its table, then one line),
    ``failed`` what could not be written, each with why (``the memory to m.npz (Permission
    denied)``).
    """

    history: Any = None
    failed: list[str] = []  # noqa: RUF012 - replaced, never changed in place


def reason(exc: OSError) -> str:
    """An OSError in a few words (``Permission denied``)."""
    return exc.strerror or str(exc) or type(exc).__name__


def check_output(path: str | None, flag: str, suffixes: tuple[str, ...] = ()) -> Path | None:
    """An output path made ready before the first trial: its folder made, writable, not a folder.

    Raises:
        ReplearnError: the path is a folder, its folder cannot be made, or is not writable.
    """
    if path is None:
        return None
    p = Path(path)
    if suffixes and p.suffix.lower() not in suffixes:
        kinds = " or ".join(x[1:].upper() for x in suffixes)
        raise ReplearnError(
            f"{flag} {path}: the file is {kinds} by its suffix; name it {' or '.join(suffixes)}."
        )
    if p.is_dir():
        raise ReplearnError(f"{flag} {path} is a folder; give a file name in it.")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ReplearnError(f"{flag} {path}: cannot make its folder ({reason(exc)}).") from None
    if not os.access(p.parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise ReplearnError(f"{flag} {path}: not writable; choose another path.")
    return p


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether two paths name one file (resolved names, or the same device and inode).

    The same name resolved covers ``..`` and symbolic links of the file or of its folders;
    ``os.path.samefile`` (device and inode) covers hard links.
    """
    pa, pb = Path(a), Path(b)
    try:
        if pa.exists() and pb.exists() and os.path.samefile(pa, pb):
            return True
    except OSError:
        pass
    try:
        return pa.resolve() == pb.resolve()
    except (OSError, RuntimeError):  # a loop of links
        return os.path.abspath(pa) == os.path.abspath(pb)


def refuse_clashes(
    outputs: Mapping[str, str | Path | None], inputs: Mapping[str, str | Path | None]
) -> None:
    """Refuse, before anything runs or is written, an output that is an input or another output.

    ``outputs`` and ``inputs`` map a flag (``--json``, ``--motion``) to its path (None: not
    given). Compared by :func:`same_file`.

    Raises:
        ReplearnError: in one line, which output is which input (or which two outputs are
            one file), and the fix.
    """
    outs = [(flag, p) for flag, p in outputs.items() if p is not None]
    ins = [(flag, p) for flag, p in inputs.items() if p is not None]
    for i, (flag, path) in enumerate(outs):
        for in_flag, in_path in ins:
            if same_file(path, in_path):
                also = "" if str(path) == str(in_path) else f" ({in_path})"
                raise ReplearnError(
                    f"{flag} {path} is the input file of {in_flag}{also}: writing it would "
                    "destroy it; write the output to another file."
                )
        for other_flag, other in outs[:i]:
            if same_file(path, other):
                raise ReplearnError(
                    f"{flag} {path} and {other_flag} {other} are one file: one output would "
                    "overwrite the other; give each its own file."
                )
