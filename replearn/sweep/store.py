"""A sweep's results on disk: a folder of Parquet files, one per finished batch of rows.

The folder (``--out results.parquet``) holds:

- ``part-<uuid>.parquet``: rows of finished runs, each file written whole to a temporary
  name (``.part-*.tmp``), flushed to disk and renamed into place (``os.replace``, atomic),
  so a file is either all there or absent. A killed sweep loses no finished row and leaves
  no half row; a started-again sweep reads the keys of the rows on disk and runs the rest.
- ``_sweep.json``: the spec and its fingerprint, written (atomically) when the folder is
  made; the same ``--out`` with another spec is refused.
- ``_sweep.lock``: held (``flock``) while a sweep writes, so two sweeps never write one
  folder at once (the lock goes with the process, also on SIGKILL).

Every file has the same schema (made from the spec before any run), and Parquet readers
skip names that start with ``_`` or ``.``: ``pyarrow.parquet.read_table(folder)``,
``pandas.read_parquet(folder)`` and ``polars.read_parquet(folder + "/*.parquet")`` read the
rows as one table.
"""

from __future__ import annotations

import dataclasses
import json
import os
import uuid
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from replearn.errors import ReplearnError
from replearn.fileio import parse_json, read_text
from replearn.runs.config import NOT_RESULT_FIELDS, RunConfig
from replearn.sweep.files import HASH_COLUMNS, FileBundle
from replearn.sweep.spec import Run, SweepSpec, canonical_json, load_spec

try:  # POSIX: one writer per folder
    import fcntl
except ImportError:  # pragma: no cover - Windows: no lock
    fcntl = None  # type: ignore[assignment]

MANIFEST = "_sweep.json"
LOCK = "_sweep.lock"

#: per-trial figures kept as list columns (one value per trial), and their types.
METRICS: dict[str, pa.DataType] = {
    "trial": pa.int64(),
    "max_abs_error": pa.float64(),
    "rms_error": pa.float64(),
    "rms_velocity_error": pa.float64(),
    "abs_sum_error": pa.float64(),
    "abs_sum_velocity_error": pa.float64(),
    "feedback_share": pa.float64(),
    "rms_command": pa.float64(),
    "saturated_steps": pa.int64(),
    "mean_abs_force_error": pa.float64(),
    "max_abs_force_error": pa.float64(),
}

#: columns of a run's outcome (beside its config's fields and the metrics).
OUTCOME: dict[str, pa.DataType] = {
    "run": pa.int64(),
    "key": pa.string(),
    "status": pa.string(),
    "error_type": pa.string(),
    "error": pa.string(),
    "traceback": pa.string(),
    "trials_done": pa.int64(),
    "ratio_last_first": pa.float64(),
}

_KIND_TYPES = {
    "word": pa.string(),
    "number": pa.float64(),
    "integer": pa.int64(),
    "switch": pa.bool_(),
    "joints": pa.list_(pa.float64()),  # one value (all joints) is a list of one
}


def _gain_type(values: Iterable[Any]) -> tuple[pa.DataType, bool]:
    """The column type of a gain over every run, and whether it is kept as JSON text."""
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.bool_(), False
    if present and all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        return pa.float64(), False
    if present and all(isinstance(v, str) for v in present):
        return pa.string(), False
    if present and all(
        isinstance(v, list) and all(isinstance(x, int | float) for x in v) for v in present
    ):
        return pa.list_(pa.float64()), False
    return pa.string(), True  # mixed (a number on some runs, a list on others): JSON


@dataclasses.dataclass(frozen=True)
class Layout:
    """The schema of a sweep's rows and how a run's config fills its columns."""

    schema: pa.Schema
    json_gains: frozenset[str]

    @classmethod
    def of(cls, runs: Sequence[Run]) -> Layout:
        """The layout for these runs (the gains' columns are the union over the runs)."""
        fields = [pa.field(k, t) for k, t in OUTCOME.items()]
        for f in dataclasses.fields(RunConfig):
            if f.name in ("gains", "plant", *NOT_RESULT_FIELDS):
                continue
            if f.name == "lock":
                fields.append(pa.field("lock", pa.list_(pa.string())))
            else:
                fields.append(pa.field(f.name, _KIND_TYPES[f.metadata["kind"]]))
        names = sorted({g for r in runs for g in r.config.gains})
        json_gains = set()
        for name in names:
            kind, as_json = _gain_type(r.config.gains.get(name) for r in runs)
            fields.append(pa.field(f"gains.{name}", kind))
            if as_json:
                json_gains.add(name)
        fields += [
            pa.field("plant.kind", pa.string()),
            pa.field("plant.spec", pa.string()),
            pa.field("plant.force", pa.float64()),
        ]
        fields += [pa.field(column, pa.string()) for column in HASH_COLUMNS.values()]
        fields += [pa.field(k, pa.list_(t)) for k, t in METRICS.items()]
        fields += [pa.field("trial_extras", pa.string()), pa.field("config", pa.string())]
        return cls(pa.schema(fields), frozenset(json_gains))

    def row(
        self, run: Run, outcome: Mapping[str, Any], files: FileBundle | None = None
    ) -> dict[str, Any]:
        """One row: the run's number, key and fields (flattened), files, then its outcome.

        ``files``: what the run's task shipped (:mod:`replearn.sweep.files`); the row has the
        sha256 of each (None in a column whose field named no file).
        """
        data = run.config.result_dict()
        row: dict[str, Any] = {"run": run.index, "key": run.key}
        for f in dataclasses.fields(RunConfig):
            if f.name not in ("gains", "plant", *NOT_RESULT_FIELDS):
                value = data[f.name]
                if f.metadata.get("kind") == "joints" and isinstance(value, int | float):
                    value = [value]
                row[f.name] = value
        for name in self.schema.names:
            if name.startswith("gains."):
                value = data["gains"].get(name[len("gains.") :])
                if name[len("gains.") :] in self.json_gains and value is not None:
                    value = canonical_json(value)
                row[name] = value
        for k, v in data["plant"].items():
            row[f"plant.{k}"] = v
        row["config"] = canonical_json(data)
        row.update((files or FileBundle()).hashes())
        for k in OUTCOME:
            if k not in ("run", "key"):
                row[k] = outcome.get(k)
        for k in METRICS:
            row[k] = outcome.get("metrics", {}).get(k)
        row["trial_extras"] = outcome.get("trial_extras")
        return row


class SweepStore:
    """The folder of one sweep's results: opened (and locked) for writing, or to read.

    Raises:
        ReplearnError: the path is a file or a folder of something else, another spec's
            results, or locked by another sweep.
    """

    def __init__(self, path: str | Path, spec: SweepSpec | None = None, *, write: bool = True):
        self.path = Path(path)
        self._lock_fd: int | None = None
        if self.path.exists() and not self.path.is_dir():
            raise ReplearnError(
                f"--out {self.path} is a file; a sweep writes a folder of Parquet files "
                "(give a new name, e.g. results.parquet)."
            )
        manifest = self.path / MANIFEST
        if spec is None:
            if not manifest.is_file():
                raise ReplearnError(f"{self.path} holds no sweep (no {MANIFEST}).")
            self.manifest = _read_manifest(manifest)
            cap = self.manifest.get("max_runs")
            self.spec = load_spec(
                _spec_tables(self.manifest["spec"]),
                max_runs=cap if isinstance(cap, int) and not isinstance(cap, bool) else None,
            )
        else:
            self.spec = spec
            self.manifest = {
                "fingerprint": spec.fingerprint(),
                "spec": spec.to_dict(),
                "source": spec.source,
                "max_runs": spec.max_runs,
            }
        self.runs = self.spec.runs()
        self.layout = Layout.of(self.runs)
        if write:
            self._open_for_writing(manifest)

    def _open_for_writing(self, manifest: Path) -> None:
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ReplearnError(f"--out {self.path}: cannot make it ({exc.strerror}).") from None
        if fcntl is not None:
            fd = os.open(self.path / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                raise ReplearnError(
                    f"--out {self.path}: another sweep is writing it now; wait for it or "
                    "give another --out."
                ) from None
            self._lock_fd = fd
        if manifest.is_file():
            held = _read_manifest(manifest)
            if held.get("fingerprint") != self.manifest["fingerprint"]:
                self.close()
                was = f" (made from {held['source']})" if held.get("source") else ""
                raise ReplearnError(
                    f"--out {self.path} holds the results of another sweep spec{was}; give "
                    "another --out, or the same spec to finish that sweep."
                )
        else:
            others = [p.name for p in self.path.iterdir() if p.name != LOCK and not _ours(p)]
            if others:
                self.close()
                raise ReplearnError(
                    f"--out {self.path} is a folder of something else ({others[0]}, ...); "
                    "give a new or a sweep's folder."
                )
            _write_bytes(manifest, json.dumps(self.manifest, indent=2).encode())
        for stale in self.path.iterdir():  # a write a kill cut short
            if _ours(stale):
                stale.unlink(missing_ok=True)

    def close(self) -> None:
        """Let another sweep write the folder."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> SweepStore:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def parts(self) -> list[Path]:
        """The finished batches' files."""
        return sorted(self.path.glob("part-*.parquet"))

    def done_keys(self) -> set[str]:
        """The keys of the runs with a row on disk.

        Raises:
            ReplearnError: a part file that cannot be read (named, with the fix).
        """
        keys: set[str] = set()
        for part in self.parts():
            try:
                keys.update(pq.read_table(part, columns=["key"]).column("key").to_pylist())
            except (pa.ArrowException, OSError) as exc:
                raise _bad_part(part, exc) from None
        return keys

    def done_hashes(self) -> dict[str, dict[str, str | None]]:
        """The file hashes of the rows on disk, by key (:data:`.files.HASH_COLUMNS`).

        None where a run's field named no file, or in a row written before rows had them.
        """
        columns = ["key", *HASH_COLUMNS.values()]
        out: dict[str, dict[str, str | None]] = {}
        for part in self.parts():
            try:
                rows = pq.read_table(part, columns=columns, schema=self.layout.schema).to_pylist()
            except (pa.ArrowException, OSError) as exc:
                raise _bad_part(part, exc) from None
            out.update((r.pop("key"), r) for r in rows)
        return out

    def write(self, rows: list[dict[str, Any]]) -> Path:
        """Write rows as one new file, whole or not at all (temp file, fsync, rename)."""
        table = pa.Table.from_pylist(rows, schema=self.layout.schema)
        name = uuid.uuid4().hex
        final = self.path / f"part-{name}.parquet"
        tmp = self.path / f".part-{name}.tmp"
        try:
            with open(tmp, "wb") as f:
                pq.write_table(table, f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, final)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        _fsync_dir(self.path)
        return final

    def table(self) -> pa.Table:
        """Every row on disk, in the spec's order (``run``).

        Raises:
            ReplearnError: a key twice (cannot happen with one writer at a time).
        """
        parts = self.parts()
        if not parts:
            return self.layout.schema.empty_table()
        tables = []
        for part in parts:
            try:
                tables.append(pq.read_table(part, schema=self.layout.schema))
            except (pa.ArrowException, OSError) as exc:
                raise _bad_part(part, exc) from None
        table = pa.concat_tables(tables)
        keys = table.column("key").to_pylist()
        if len(set(keys)) != len(keys):
            raise ReplearnError(f"{self.path}: a run has two rows; the folder was changed.")
        return table.sort_by("run")


def _read_manifest(path: Path) -> dict[str, Any]:
    """A folder's ``_sweep.json``: a table with the spec and its fingerprint."""
    where = f"sweep manifest {path}"
    data = parse_json(read_text(path, "sweep manifest", "config"), where)
    if (
        not isinstance(data, dict)
        or not isinstance(data.get("spec"), dict)
        or not isinstance(data["spec"].get("base"), dict)
        or not isinstance(data["spec"].get("grid"), dict)
    ):
        raise ReplearnError(
            f"{where} is not a sweep's manifest (a table with its spec); the folder was "
            "changed: give a new --out."
        )
    return data


def _bad_part(part: Path, exc: Exception) -> ReplearnError:
    return ReplearnError(
        f"{part}: cannot be read as Parquet ({type(exc).__name__}: {exc}); move it out of the "
        "folder and start the sweep again (its runs are run again)."
    )


def _spec_tables(stored: Mapping[str, Any]) -> dict[str, Any]:
    """A manifest's spec (SweepSpec.to_dict) back into TOML's tables."""
    tables = {"base": stored["base"], "grid": stored["grid"]}
    if stored.get("random"):
        tables["random"] = stored["random"]
    return tables


def _ours(path: Path) -> bool:
    """A temporary file of a write (left behind where a kill cut it short)."""
    return path.name.startswith((".part-", f".{MANIFEST}.")) and path.name.endswith(".tmp")


def _write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - a system without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)
