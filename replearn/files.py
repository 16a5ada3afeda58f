"""Files written whole or not at all, with the permissions the user's umask gives."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def _mode() -> int:
    """0666 less the process's umask: what ``open(path, "w")`` would have made."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_atomically(path: str | Path, content: str | bytes | Callable[[str], None]) -> Path:
    """Write ``path`` through a temporary file beside it and a rename (never half a file).

    ``content`` is text, bytes, or a function that writes the temporary file given its path
    (``np.savez``). The file gets the mode a plain ``open`` would give it (0644 under the
    usual umask), not the temporary file's 0600.
    """
    p = Path(path)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        if callable(content):
            os.close(fd)
            content(tmp)
        else:
            with os.fdopen(fd, "wb" if isinstance(content, bytes) else "w") as f:
                f.write(content)
        os.chmod(tmp, _mode())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p
