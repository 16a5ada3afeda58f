"""The files a sweep's runs read, shipped with their tasks: workers need not see the client's.

A run names its URDF (``robot``, ``model``), its motion and its memory by path. On the
client, :func:`pack` reads every such file that it can read once, keys its bytes by their
sha256 and gives each run a :class:`FileBundle` (which field names which content). The
runner makes each content one Dask task of its own, keyed ``replearn-file-<sha256>`` (so a
file is sent once, and made again from the scheduler's copy if the worker holding it
dies); a run's task takes the contents it needs. On the worker, :func:`localise` checks
each content's sha256, writes it once into a private folder named by the hash (keeping
the file's name: a robot's name is its URDF's stem) and points the config's fields at
those copies; :meth:`Localised.restore` writes the client's paths back into the outcome's
texts (an error names the file as the client named it). Meshes are not shipped: loading a
URDF for its dynamics reads none (:func:`replearn.model.loading.load_robot`), nor does the
MuJoCo plant (it drops visuals and collision shapes).

A field the client cannot read as a file (a robot's name, ``two_link_ch4``; a path only
the workers have) is left as it is, with no hash.
"""

from __future__ import annotations

import hashlib
import tempfile
import threading
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from replearn.errors import ReplearnError
from replearn.fileio import write_atomically
from replearn.runs.config import RunConfig

#: the RunConfig fields that may name a file a run reads.
FILE_FIELDS = ("robot", "model", "motion", "memory")
#: a row's column with the sha256 of the file a field named (None: no file was shipped).
HASH_COLUMNS = {name: f"{name}_sha256" for name in FILE_FIELDS}
#: the Dask key of a content: this prefix and its sha256.
KEY_PREFIX = "replearn-file-"


@dataclass(frozen=True)
class ShippedFile:
    """One file a run reads: the field that names it, its path there, its content's hash.

    Attributes:
        field: the RunConfig field (one of :data:`FILE_FIELDS`).
        path: the field's text on the client (the path as the spec gives it).
        sha256: the hex sha256 of the file's bytes, read on the client.
    """

    field: str
    path: str
    sha256: str

    @property
    def name(self) -> str:
        """The file's own name, which its copy on a worker keeps."""
        return Path(self.path).name


@dataclass(frozen=True)
class FileBundle:
    """The files one run reads, as shipped with its task (their contents travel beside)."""

    files: tuple[ShippedFile, ...] = ()

    def hashes(self) -> dict[str, str | None]:
        """The row's hash columns (:data:`HASH_COLUMNS`): sha256 by field, None where none."""
        by_field = {f.field: f.sha256 for f in self.files}
        return {column: by_field.get(name) for name, column in HASH_COLUMNS.items()}

    @property
    def sha256s(self) -> tuple[str, ...]:
        """The contents this run needs (each once)."""
        return tuple(dict.fromkeys(f.sha256 for f in self.files))


@dataclass(frozen=True)
class Packed:
    """What :func:`pack` read: a bundle per config (in order) and each content once."""

    bundles: tuple[FileBundle, ...]
    contents: dict[str, bytes]


def _readable(text: str) -> Path | None:
    """The file a field's text names, if the client has it (else None: a robot's name)."""
    try:
        path = Path(text).expanduser()
        return path if path.is_file() else None
    except (OSError, ValueError):  # not a name a file can have: a robot's name
        return None


def pack(configs: Iterable[RunConfig]) -> Packed:
    """Read the files the configs name, each path once; a bundle per config.

    Raises:
        ReplearnError: a file that exists but cannot be read (named, with why).
    """
    by_text: dict[str | None, str | None] = {None: None}  # a field's text -> its sha256
    contents: dict[str, bytes] = {}
    bundles = []
    for config in configs:
        files = []
        for name in FILE_FIELDS:
            text = getattr(config, name)
            if text not in by_text:
                by_text[text] = _read(text, name, contents)
            sha = by_text[text]
            if sha is not None:
                files.append(ShippedFile(name, text, sha))
        bundles.append(FileBundle(tuple(files)))
    return Packed(tuple(bundles), contents)


def _read(text: str, name: str, contents: dict[str, bytes]) -> str | None:
    """The sha256 of the file ``text`` names (its bytes kept in ``contents``), or None."""
    path = _readable(text)
    if path is None:
        return None
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ReplearnError(
            f"sweep: cannot read the {name} file {text} ({exc.strerror}); a sweep sends the "
            "files its runs read to the workers, so the client must be able to read them."
        ) from None
    sha = hashlib.sha256(data).hexdigest()
    contents.setdefault(sha, data)
    return sha


def content(data: bytes) -> bytes:
    """A file's bytes as a Dask task of their own (the task the key of a content names)."""
    return data


@dataclass(frozen=True)
class Localised:
    """A config whose files point at the worker's copies, and the way back to the client's.

    Attributes:
        config_data: the config's ``to_dict`` form with the copies' paths.
        paths: (the copy's path on the worker, the client's path) of each file.
    """

    config_data: dict[str, Any]
    paths: tuple[tuple[str, str], ...]

    def restore(self, outcome: dict[str, Any]) -> dict[str, Any]:
        """The outcome with the client's paths in its texts, where a copy's path was."""
        for key in ("error", "traceback", "trial_extras"):
            text = outcome.get(key)
            if isinstance(text, str):
                for local, client in self.paths:
                    text = text.replace(local, client)
                outcome[key] = text
        return outcome


_LOCK = threading.Lock()
_FOLDER: list[Path] = []  # the process's folder of copies, made when first needed
_CHECKED: set[Path] = set()  # copies written (and so checked) by this process


def _folder() -> Path:
    """This process's private folder of copies, made when first needed.

    In the Dask worker's scratch space (removed with the worker), else a new temporary folder.
    """
    if not _FOLDER:
        try:
            from distributed import get_worker

            base = Path(get_worker().local_directory) / "replearn-files"
            base.mkdir(mode=0o700, parents=True, exist_ok=True)
        except (ImportError, ValueError):  # not on a Dask worker (a run made directly)
            base = Path(tempfile.mkdtemp(prefix="replearn-files-"))
        _FOLDER.append(base.resolve())
    return _FOLDER[0]


def _copy(file: ShippedFile, data: bytes) -> Path:
    """The worker's copy of a file: ``<folder>/<sha256>/<name>``, written once, checked."""
    with _LOCK:
        where = _folder() / file.sha256 / file.name
        if where not in _CHECKED:
            if hashlib.sha256(data).hexdigest() != file.sha256:
                raise ReplearnError(
                    f"sweep: the {file.field} file {file.path} reached the worker changed (its "
                    "sha256 differs from the client's); run the sweep again."
                )
            where.parent.mkdir(mode=0o700, exist_ok=True)
            write_atomically(where, data)
            _CHECKED.add(where)
    return where


def localise(
    config_data: Mapping[str, Any], bundle: FileBundle, contents: Mapping[str, bytes]
) -> Localised:
    """A config's files written on this worker (once per content) and its fields on them.

    Raises:
        ReplearnError: a content that is missing or whose sha256 is not the client's.
    """
    data = dict(config_data)
    paths = []
    for file in bundle.files:
        if data.get(file.field) != file.path:
            raise ReplearnError(
                f"sweep: the task's {file.field} is {data.get(file.field)!r}, not the shipped "
                f"file {file.path!r}; a bug in the sweep's runner."
            )
        if file.sha256 not in contents:
            raise ReplearnError(
                f"sweep: the content of the {file.field} file {file.path} did not reach the "
                "worker; run the sweep again."
            )
        copy = str(_copy(file, contents[file.sha256]))
        data[file.field] = copy
        paths.append((copy, file.path))
    return Localised(data, tuple(paths))


def needed(bundles: Sequence[FileBundle]) -> tuple[str, ...]:
    """The contents a task of these runs' bundles needs (each once)."""
    return tuple(dict.fromkeys(sha for b in bundles for sha in b.sha256s))
