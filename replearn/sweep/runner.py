"""Running a sweep on Dask: one task per run (or per batch), rows written as runs finish.

:func:`run_sweep` expands the spec (every run checked first), opens the results folder
(:class:`~replearn.sweep.store.SweepStore`), skips the runs with a row on disk, submits the
rest (``client.submit``, one task per run, or per batch of runs that simulate in lockstep:
:mod:`replearn.sweep.batched`) to a ``dask.distributed`` cluster (a
``LocalCluster`` of processes, one per core, by default; an existing one by its scheduler's
address) and writes each batch that :func:`dask.distributed.as_completed` hands back. The
files the runs read (URDFs, motion, memory) go with the tasks (:mod:`replearn.sweep.files`),
so the workers need not see the client's files; each row has their sha256, and a folder
whose rows read a file that has changed since is refused.

A run that fails is a row, not the end of the sweep: status ``error`` for a
:class:`~replearn.errors.ReplearnError` (a divergence, a law that does not drive the plant,
...) and ``exception`` for anything else (a bug; the traceback is in the row), with the
error's type and text and the figures of the trials finished before it.
"""

from __future__ import annotations

import logging
import os
import sys
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from replearn.errors import ReplearnError
from replearn.sweep.batched import plan, run_group
from replearn.sweep.files import HASH_COLUMNS, KEY_PREFIX, FileBundle, content, needed, pack
from replearn.sweep.outcome import _failure, run_one
from replearn.sweep.spec import SweepSpec, load_spec
from replearn.sweep.store import SweepStore

#: statuses of a run that did not finish its trials.
FAILED = ("error", "exception")
#: most runs per lockstep task when neither the call nor the spec's ``[sweep]`` says.
DEFAULT_BATCH = 64


@dataclass
class SweepResult:
    """A sweep's results folder, with what this call did.

    Attributes:
        out: the results folder.
        spec: the sweep's spec.
        ran: runs made by this call.
        skipped: runs already on disk when it started (a resumed sweep).
        total: runs in the spec.
        interrupted: the call stopped early (Ctrl-C); the rows written so far are kept.
    """

    out: Path
    spec: SweepSpec
    ran: int = 0
    skipped: int = 0
    total: int = 0
    interrupted: bool = False
    _store: SweepStore | None = field(default=None, repr=False)

    def _reader(self) -> SweepStore:
        if self._store is None:
            self._store = SweepStore(self.out, self.spec, write=False)
        return self._store

    def table(self) -> Any:
        """Every row on disk as a :class:`pyarrow.Table`, in the spec's order."""
        return self._reader().table()

    def to_pandas(self) -> Any:
        """The rows as a pandas DataFrame (needs pandas)."""
        return self.table().to_pandas()

    def counts(self) -> Counter:
        """Rows by status (``complete``, ``stopped``, ``error``, ``exception``)."""
        return Counter(self.table().column("status").to_pylist())

    def summary(self) -> str:
        """What the sweep holds: runs by status, failures by type, the first few failures."""
        table = self.table()
        rows = table.select(["run", "status", "error_type", "error"]).to_pylist()
        counts = Counter(r["status"] for r in rows)
        types = Counter(r["error_type"] for r in rows if r["status"] in FAILED)
        parts = [f"{n} {s}" for s, n in sorted(counts.items())]
        missing = self.total - len(rows)
        if missing:
            parts.append(f"{missing} not run yet")
        line = f"{self.total} runs in {self.out}: {', '.join(parts) or 'none'}"
        if types:
            line += f" (failures by type: {', '.join(f'{t} {n}' for t, n in types.items())})"
        line += f"; {self.ran} run now, {self.skipped} already done."
        lines = [line]
        values = {r.index: r.values for r in self._reader().runs}
        failed = [r for r in rows if r["status"] in FAILED]
        for r in failed[:5]:
            at = ", ".join(f"{k}={v!r}" for k, v in values[r["run"]].items())
            lines.append(f"  run {r['run']} ({at}): {r['error']}")
        if len(failed) > 5:
            lines.append(f"  ... and {len(failed) - 5} more (the 'error' column).")
        return "\n".join(lines)

    def plot(self, path: str | Path | None = None) -> Any:
        """The last/first RMS ratio against each swept axis (:func:`plot_sweep`)."""
        from replearn.sweep.plot import plot_sweep

        return plot_sweep(self, path)


def run_sweep(
    spec: str | Path | Mapping[str, Any] | SweepSpec,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    client: Any = None,
    progress: bool = True,
    batch: int | None = None,
    batch_dynamics: str | None = None,
) -> SweepResult:
    """Run every run of a sweep not yet in ``out``; rows are written as runs finish.

    Args:
        spec: a spec TOML file, its tables as a mapping, or a SweepSpec.
        out: the results folder (a Parquet dataset; made if missing).
        scheduler: the address of a running Dask scheduler (``tcp://host:8786``); None
            starts a ``LocalCluster`` of ``workers`` processes, one thread each.
        workers: local worker processes (default: one per core); not with ``scheduler``.
        client: a ``dask.distributed.Client`` to use instead (neither of the above).
        progress: a tqdm bar over the runs on stderr.
        batch: runs that batch (:mod:`replearn.runs.batch`: same robot, plant and motion,
            any law) go in tasks of up to this many, simulated in lockstep; the
            rows of a task are written when it finishes. 1: one task per run. None: the
            spec's ``[sweep] batch``, else :data:`DEFAULT_BATCH`.
        batch_dynamics: the batch's ABA (:func:`replearn.runs.batch.run_batch`): 'loop' (rows
            bit for bit those of single runs) or 'parallel' (abaInParallel, faster, equal to
            rounding, ~1e-12). None: 'parallel' if the spec's ``[sweep] fast_dynamics`` is
            true, else 'loop'.

    Returns:
        The SweepResult (``.table()``, ``.summary()``, ``.plot(path)``).

    Raises:
        ReplearnError: a bad spec (before any run), another spec's ``out``, a bad option.
        KeyboardInterrupt: Ctrl-C; the rows written are kept (``exc.result`` says how many).
    """
    spec = load_spec(spec)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)):
        raise ReplearnError(f"--workers is a whole number >= 1; got {workers!r}.")
    if workers is not None and workers < 1:
        raise ReplearnError(f"--workers is a whole number >= 1; got {workers}.")
    batching = _batching(spec, batch, batch_dynamics)
    if sum(x is not None for x in (scheduler, workers, client)) > 1:
        raise ReplearnError(
            "give one of --scheduler (a running cluster) and --workers (a local one)."
        )
    store = SweepStore(out, spec)
    result = SweepResult(Path(out), spec, total=len(store.runs), _store=None)
    try:
        packed = pack(r.config for r in store.runs)  # each file read once, here
        bundles = dict(zip((r.key for r in store.runs), packed.bundles, strict=True))
        done = store.done_hashes()
        _refuse_changed(store, done, bundles)
        todo = [r for r in store.runs if r.key not in done]
        result.skipped = len(store.runs) - len(todo)
        if todo:
            _run(
                store, todo, result, scheduler, workers, client, progress, batching,
                bundles, packed.contents,
            )  # fmt: skip
    finally:
        store.close()
    return result


def _run(
    store: SweepStore,
    todo: list,
    result: SweepResult,
    scheduler: str | None,
    workers: int | None,
    client: Any,
    progress: bool,
    batching: tuple[int, str] = (64, "loop"),
    bundles: Mapping[str, FileBundle] | None = None,
    contents: Mapping[str, bytes] | None = None,
) -> None:
    from concurrent.futures import CancelledError

    from dask.distributed import Client, LocalCluster, as_completed
    from tqdm import tqdm

    cluster = own_client = None
    bar = None
    try:
        if client is None:
            if scheduler is not None:
                try:
                    own_client = Client(scheduler, timeout="10s")
                except (OSError, TimeoutError) as exc:
                    raise ReplearnError(
                        f"--scheduler {scheduler}: cannot reach it ({exc}); start one with "
                        "`dask scheduler` or leave --scheduler out to run here."
                    ) from None
                except ValueError as exc:  # not an address at all ("missing port number")
                    raise ReplearnError(
                        f"--scheduler {scheduler}: not a scheduler's address ({exc}); write "
                        "tcp://HOST:8786."
                    ) from None
            else:
                cluster = LocalCluster(
                    n_workers=workers or _cores(),
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                own_client = Client(cluster)
            client = own_client
        by_key = {}
        futures = []
        workers_now = len(client.scheduler_info().get("workers", {})) or 1
        batch, dynamics = batching
        files = {r.key: (bundles or {}).get(r.key) or FileBundle() for r in todo}
        # Each file's bytes once, as a task keyed by their hash, that the runs' tasks take:
        # the workers need not see the client's files (replearn.sweep.files).
        shipped = {
            sha: client.submit(content, (contents or {})[sha], key=f"{KEY_PREFIX}{sha}", pure=False)
            for sha in needed(list(files.values()))
        }
        for task in plan(todo, batch, workers_now):
            task_files = [files[run.key] for run in task]
            contents = {sha: shipped[sha] for sha in needed(task_files)}
            if len(task) == 1:
                future = client.submit(
                    run_one,
                    task[0].config.to_dict(),
                    task_files[0],
                    contents,
                    key=f"replearn-sweep-{task[0].key}",
                    pure=False,
                )
            else:  # a batch: its rows are written together when it finishes
                future = client.submit(
                    run_group,
                    [run.config.to_dict() for run in task],
                    dynamics,
                    task_files,
                    contents,
                    key=f"replearn-batch-{task[0].key}-{len(task)}",
                    pure=False,
                )
            by_key[future.key] = task
            futures.append(future)
        bar = tqdm(
            total=result.total,
            initial=result.skipped,
            unit="run",
            desc="sweep",
            file=sys.stderr,
            disable=not progress,
            dynamic_ncols=True,
        )
        failed = 0
        finished = as_completed(futures)
        futures = []  # as_completed holds them; each is let go once written
        for batch in finished.batches():
            rows = []
            cancelled = False
            for future in batch:
                task = by_key[future.key]
                try:
                    outcomes = future.result()
                except CancelledError:  # not the runs' doing: no row, they run next time
                    cancelled = True
                    continue
                except Exception as exc:  # the task itself could not run (a worker died)
                    outcomes = [_failure(exc)] * len(task)
                if len(task) == 1 and isinstance(outcomes, dict):
                    outcomes = [outcomes]
                for run, outcome in zip(task, outcomes, strict=True):
                    rows.append(store.layout.row(run, outcome, files[run.key]))
                    failed += outcome["status"] in FAILED
                future.release()
            if rows:
                store.write(rows)
            result.ran += len(rows)
            bar.update(len(rows))
            if failed:
                bar.set_postfix(failed=failed, refresh=False)
            if cancelled:
                raise ReplearnError(
                    "the Dask cluster cancelled the runs (it shut down or lost this client); "
                    f"the {result.skipped + result.ran} finished rows are kept in "
                    f"{store.path}: run the same command again to finish."
                )
    except KeyboardInterrupt as exc:
        result.interrupted = True
        # Counted from the disk: the signal may land between a batch's rename and its count.
        result.ran = len(store.done_keys()) - result.skipped
        exc.result = result  # type: ignore[attr-defined]
        raise
    finally:
        if bar is not None:
            bar.close()
        if own_client is not None:
            own_client.close()
        if cluster is not None:
            cluster.close()


def _refuse_changed(
    store: SweepStore,
    done: Mapping[str, Mapping[str, str | None]],
    bundles: Mapping[str, FileBundle],
) -> None:
    """Refuse to finish a sweep whose rows on disk read a file that has changed since.

    Raises:
        ReplearnError: the first such file, with its hashes then and now.
    """
    for run in store.runs:
        then = done.get(run.key)
        if then is None:
            continue
        bundle = bundles.get(run.key) or FileBundle()
        now = bundle.hashes()
        for file in bundle.files:
            column = HASH_COLUMNS[file.field]
            was = then.get(column)
            if was is not None and was != now[column]:
                raise ReplearnError(
                    f"--out {store.path}: its rows ran the {file.field} file {file.path} as it "
                    f"was (sha256 {was[:12]}...), not as it is now "
                    f"({str(now[column])[:12]}...); give another --out to run the file as it "
                    "is, or put the old file back to finish the sweep."
                )


def _batching(spec: SweepSpec, batch: Any, dynamics: Any) -> tuple[int, str]:
    """The tasks' size and the batch's ABA: the call's, else the spec's, else the defaults."""
    if batch is None:
        batch = spec.batch if spec.batch is not None else DEFAULT_BATCH
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise ReplearnError(f"--batch is a whole number >= 1 (1: no batching); got {batch!r}.")
    if dynamics is None:
        dynamics = "parallel" if spec.fast_dynamics else "loop"
    if dynamics not in ("loop", "parallel"):
        raise ReplearnError(
            f"batch_dynamics is 'loop' or 'parallel' (--fast-dynamics); got {dynamics!r}."
        )
    return batch, dynamics


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def open_sweep(out: str | Path) -> SweepResult:
    """The SweepResult of a results folder on disk (to read its table, or plot it)."""
    store = SweepStore(out, write=False)
    return SweepResult(Path(out), store.spec, total=len(store.runs), _store=store)
