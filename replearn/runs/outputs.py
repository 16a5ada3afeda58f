"""Output files: paths made ready before a run, and files written whole or not at all."""

from __future__ import annotations

import os
from pathlib import Path

from replearn.errors import ReplearnError
from replearn.files import write_atomically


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
        raise ReplearnError(f"{flag} {path}: cannot make its folder ({exc.strerror}).") from None
    if not os.access(p.parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise ReplearnError(f"{flag} {path}: not writable; choose another path.")
    return p


__all__ = ["check_output", "write_atomically"]
