"""Files in and out behind one wall: every reader's failure is a one-line ReplearnError.

Input files (a config, a sweep spec, a motion, a memory, a trial log) are read here:

- their size is checked from the file system before a byte is read, against a cap per
  kind: 64 MB for text descriptions (configs, sweep specs; ``REPLEARN_MAX_CONFIG_MB``
  raises it) and 512 MB for data (motions, memories, trial logs, and an NPZ's unpacked
  arrays; ``REPLEARN_MAX_DATA_MB``);
- text is UTF-8, with or without a byte-order mark; UTF-16 and UTF-32 (by their mark),
  NUL bytes and other encodings are refused by name, with the line and column of the first
  bad byte;
- TOML and JSON are parsed with their errors (line and column), a nesting too deep, and
  (JSON) a key given twice said in one line;
- CSV tables have one header of distinct names and rows of as many finite numbers,
  each failure at its line and column;
- NPZ archives are zips of plain ``.npy`` arrays: a renamed ``.npy``, an empty or truncated
  file, pickled objects and arrays beyond the cap are refused before they are loaded.

Output files are written whole or not at all (:func:`write_atomically`).
"""

from __future__ import annotations

import codecs
import csv
import difflib
import io
import json
import math
import os
import re
import tempfile
import tomllib
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from replearn.errors import ReplearnError

MB = 2**20
#: kind -> (the environment variable that raises its cap, the cap in MB).
CAPS = {"config": ("REPLEARN_MAX_CONFIG_MB", 64.0), "data": ("REPLEARN_MAX_DATA_MB", 512.0)}
#: what each kind of file is, for the messages.
_KIND_TEXT = {"config": "configs and sweep specs", "data": "motions, memories and trial logs"}


def cap_bytes(kind: str) -> int:
    """The largest file of ``kind`` ('config' or 'data') that is read, in bytes.

    Raises:
        ReplearnError: the environment variable that raises it is not a number of MB > 0.
    """
    name, default = CAPS[kind]
    text = os.environ.get(name)
    if text is None:
        return int(default * MB)
    try:
        mb = float(text)
    except ValueError:
        mb = math.nan
    if not (mb > 0 and math.isfinite(mb)):
        raise ReplearnError(f"{name}={text!r}: the cap is a number of MB > 0 (e.g. {name}=1024).")
    return int(mb * MB)


def _size_text(n: float) -> str:
    return f"{n / MB:.3g} MB" if n >= 0.1 * MB else f"{n:.0f} bytes"


def too_big(where: str, size: float, kind: str, what: str = "the file") -> ReplearnError:
    """The error of a file (or its content) above its kind's cap, saying how to raise it."""
    name, _ = CAPS[kind]
    cap = cap_bytes(kind)
    return ReplearnError(
        f"{where}: {what} is {_size_text(size)}, above the cap of {_size_text(cap)} for "
        f"{_KIND_TEXT[kind]}; set {name} (in MB) higher to read it."
    )


def as_path(path: Any, where: str) -> Path:
    """``path`` as a Path, or a ReplearnError for what is not a path (a number, None)."""
    if isinstance(path, str | os.PathLike):
        text = os.fspath(path)
        if isinstance(text, bytes) or not text.strip() or "\0" in text:
            raise ReplearnError(f"{where}: {path!r} is not a file name; give a path.")
        return Path(text)
    raise ReplearnError(
        f"{where} takes a path (str or Path); got {type(path).__name__} {path!r:.60}."
    )


def input_file(path: Any, flag: str, kind: str, missing: str = "") -> Path:
    """An input file that exists, is a regular file and is within its kind's size cap.

    ``flag`` names it in the messages (``--motion``); ``missing`` is the fix said when there
    is no such file (``give a .toml or .json``).

    Raises:
        ReplearnError: not a path, no file, a folder or a device, or above the cap.
    """
    p = as_path(path, flag)
    try:
        st = p.stat()
    except OSError as exc:
        if not p.exists():
            hint = f"; {missing}" if missing else ""
            raise ReplearnError(f"{flag}: no file '{p}'{hint}.") from None
        raise ReplearnError(f"{flag} {p}: cannot read it ({exc.strerror or exc}).") from None
    if p.is_dir():
        raise ReplearnError(f"{flag} {p} is a folder; give a file.")
    if not p.is_file():
        raise ReplearnError(f"{flag} {p} is not a regular file (a device, a pipe); give a file.")
    if st.st_size > cap_bytes(kind):
        raise too_big(f"{flag} {p}", st.st_size, kind)
    return p


def read_bytes(path: Any, flag: str, kind: str, missing: str = "") -> bytes:
    """The bytes of an input file, its size checked before it is read (:func:`input_file`)."""
    p = input_file(path, flag, kind, missing)
    where = f"{flag} {p}"
    cap = cap_bytes(kind)
    try:
        with p.open("rb") as f:
            data = f.read(cap + 1)
    except OSError as exc:
        raise ReplearnError(f"{where}: cannot read it ({exc.strerror or exc}).") from None
    if len(data) > cap:  # it grew since it was measured
        raise too_big(where, len(data), kind)
    return data


def decode(data: bytes, where: str) -> str:
    """UTF-8 text, with or without a byte-order mark; any other encoding refused by name."""
    if data.startswith(codecs.BOM_UTF8):
        data = data[len(codecs.BOM_UTF8) :]
    else:
        for bom, name in (
            (codecs.BOM_UTF32_LE, "UTF-32"),
            (codecs.BOM_UTF32_BE, "UTF-32"),
            (codecs.BOM_UTF16_LE, "UTF-16"),
            (codecs.BOM_UTF16_BE, "UTF-16"),
        ):
            if data.startswith(bom):
                raise ReplearnError(
                    f"{where}: the file is {name} text (by its byte-order mark); replearn "
                    "reads UTF-8: save it as UTF-8."
                )
    nul = data.find(b"\0")
    if nul >= 0:
        line, col = _position(data, nul)
        raise ReplearnError(
            f"{where}: a NUL byte at line {line}, column {col}: a binary file, or UTF-16/32 "
            "text without its mark; give UTF-8 text."
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line, col = _position(data, exc.start)
        raise ReplearnError(
            f"{where}: not UTF-8 text (byte 0x{data[exc.start]:02x} at line {line}, column "
            f"{col}); save it as UTF-8."
        ) from None


def _position(data: bytes, offset: int) -> tuple[int, int]:
    line = data.count(b"\n", 0, offset) + 1
    return line, offset - (data.rfind(b"\n", 0, offset) + 1) + 1


def read_text(path: Any, flag: str, kind: str, missing: str = "") -> str:
    """An input file's text (:func:`read_bytes`, then :func:`decode`)."""
    data = read_bytes(path, flag, kind, missing)
    return decode(data, f"{flag} {Path(path)}")


def parse_toml(text: str, where: str) -> dict[str, Any]:
    """A TOML document, or a ReplearnError with its line and column."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ReplearnError(f"{where}: not valid TOML: {exc}.") from None
    except RecursionError:
        raise ReplearnError(f"{where}: arrays or tables nested too deep for a TOML file.") from None
    except ValueError as exc:  # e.g. an integer of more digits than Python reads
        raise ReplearnError(f"{where}: not valid TOML: {exc}.") from None


def _no_twice(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise _Twice(k)
        out[k] = v
    return out


class _Twice(ValueError):
    pass


def parse_json(text: str, where: str) -> Any:
    """A JSON document (a key given twice is an error), or a ReplearnError with its line."""
    try:
        return json.loads(text, object_pairs_hook=_no_twice)
    except json.JSONDecodeError as exc:
        raise ReplearnError(
            f"{where}: not valid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}."
        ) from None
    except _Twice as exc:
        raise ReplearnError(f"{where}: the key '{exc}' is given twice; keep one.") from None
    except RecursionError:
        raise ReplearnError(f"{where}: arrays or objects nested too deep for JSON.") from None
    except ValueError as exc:  # e.g. an integer of more digits than Python reads
        raise ReplearnError(f"{where}: not valid JSON: {exc}.") from None


def toml_value(value: Any) -> str:
    """A value as TOML writes it (a bool, a number, a string, a list of them)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        # TOML's basic string: JSON's escapes are TOML's, but DEL must be escaped too and
        # characters beyond ASCII are written as they are (no surrogate pairs).
        return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise ReplearnError(f"cannot write {value!r} as TOML.")


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """`` Did you mean 'trials'?`` for a name close to a known one, else ''."""
    close = difflib.get_close_matches(str(name), [str(k) for k in known], n=2)
    return f" Did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


#: a number in a CSV cell: decimal, with an optional exponent (not Python's 1_000 or 0x10).
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


def read_csv(path: Any, flag: str, what: str = "value") -> tuple[list[str], np.ndarray, list[int]]:
    """A CSV table of numbers: the header's names, the rows (n, columns), their line numbers.

    Blank lines and lines starting with ``#`` are skipped; the names are stripped and must
    be distinct and non-empty; every row has one finite number per column. ``what`` names
    the values in the messages ("joint position").

    Raises:
        ReplearnError: an unreadable file, an empty one, a name twice or empty, a row of
            another length, or a value that is not a finite number (line and column).
    """
    text = read_text(path, flag, "data")
    where = f"{flag} {Path(path)}"
    lines = [
        (k, line)
        for k, line in enumerate(io.StringIO(text, newline=None), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise ReplearnError(f"{where}: the file is empty; give a header and rows.")
    try:
        table = [(k, next(csv.reader([line]), [])) for k, line in lines]
    except csv.Error as exc:
        raise ReplearnError(f"{where}: not a CSV table ({exc}).") from None
    head_line, header = table[0][0], [h.strip() for h in table[0][1]]
    for i, name in enumerate(header):
        if not name:
            raise ReplearnError(
                f"{where} line {head_line}: column {i + 1} of the header has no name."
            )
        if name in header[:i]:
            raise ReplearnError(
                f"{where} line {head_line}: the column '{name}' is named twice (columns "
                f"{header.index(name) + 1} and {i + 1}); keep one."
            )
    rows = np.empty((len(table) - 1, len(header)))
    numbers = []
    for r, (k, row) in enumerate(table[1:]):
        if len(row) != len(header):
            raise ReplearnError(
                f"{where} line {k}: {len(row)} values for the {len(header)} columns "
                f"({', '.join(header)})."
            )
        for c, cell in enumerate(row):
            x = float(cell) if _NUMBER.fullmatch(cell.strip()) else math.nan
            if not math.isfinite(x):
                raise ReplearnError(
                    f"{where} line {k} (row {r + 1}), column '{header[c]}': "
                    f"{cell.strip()!r:.40} is not a finite number; every {what} is one."
                )
            rows[r, c] = x
        numbers.append(k)
    if not numbers:
        raise ReplearnError(f"{where}: a header and no rows; give one row per sample.")
    return header, rows, numbers


def read_npz(path: Any, flag: str, missing: str = "") -> dict[str, np.ndarray]:
    """The arrays of an NPZ archive (``np.savez``), each checked before it is loaded.

    Raises:
        ReplearnError: no file, above the cap (the file or an array unpacked), a ``.npy``
            or other file that is not a zip, an empty or truncated archive, a member that
            is not an array, or an array of Python objects (pickles are never loaded).
    """
    p = input_file(path, flag, "data", missing)
    where = f"{flag} {p}"
    cap = cap_bytes("data")
    with p.open("rb") as f:
        head = f.read(6)
    if not head:
        raise ReplearnError(f"{where}: the file is empty (0 bytes); write it again.")
    if head.startswith(b"\x93NUMPY"):
        raise ReplearnError(
            f"{where}: a single .npy array named .npz; an NPZ holds arrays by name: save "
            "them with np.savez(path, name=array, ...)."
        )
    if not head.startswith(b"PK"):
        raise ReplearnError(
            f"{where}: not an NPZ archive (a zip of .npy arrays, as np.savez writes)."
        )
    out: dict[str, np.ndarray] = {}
    try:
        with zipfile.ZipFile(p) as zf:
            infos = zf.infolist()
            unpacked = sum(i.file_size for i in infos)
            if unpacked > cap:
                raise too_big(where, unpacked, "data", "its content unpacked")
            for info in infos:
                name = info.filename
                if not name.endswith(".npy"):
                    raise ReplearnError(
                        f"{where}: '{name}' in the archive is not an array (.npy); an NPZ file "
                        "holds arrays only."
                    )
                with zf.open(info) as member:
                    out[name[: -len(".npy")]] = _read_array(member, where, name, cap)
    except ReplearnError:
        raise
    except Exception as exc:  # noqa: BLE001 - a damaged archive fails in many ways
        raise ReplearnError(
            f"{where}: cannot be read as NPZ ({type(exc).__name__}: {exc}); the file is "
            "truncated or damaged: write it again."
        ) from None
    return out


def _read_array(member: Any, where: str, name: str, cap: int) -> np.ndarray:
    """One ``.npy`` member: its header read first (dtype, shape) and its size checked."""
    from numpy.lib import format as fmt

    version = fmt.read_magic(member)
    if version == (1, 0):
        shape, fortran, dtype = fmt.read_array_header_1_0(member)
    elif version == (2, 0):
        shape, fortran, dtype = fmt.read_array_header_2_0(member)
    else:
        raise ReplearnError(f"{where}: '{name}' is an .npy of version {version}; save it again.")
    if dtype.hasobject:
        raise ReplearnError(
            f"{where}: '{name}' holds Python objects (pickled), which replearn never loads; "
            "save plain numbers or text."
        )
    size = math.prod(shape) * dtype.itemsize
    if size > cap:
        raise too_big(where, size, "data", f"the array '{name}'")
    if dtype.itemsize == 0:
        return np.empty(shape, dtype)
    data = member.read(size + 1)
    if len(data) != size:
        raise ReplearnError(
            f"{where}: the array '{name}' has {len(data)} of its {size} bytes; the file is "
            "truncated or damaged: write it again."
        )
    array = np.frombuffer(data, dtype=dtype).copy()
    return array.reshape(shape, order="F" if fortran else "C")


def _mode() -> int:
    """0666 less the process's umask: what ``open(path, "w")`` would have made."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_atomically(path: Path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename (never half a file).

    A symbolic link at ``path`` is replaced by the file, not written through. The file gets
    the mode a plain ``open`` would give it (0644 under the usual umask), not mkstemp's 0600.
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
        os.chmod(tmp, _mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
