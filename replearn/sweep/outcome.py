"""One run's outcome in a sweep: what becomes its row (status, error, per-trial figures)."""

from __future__ import annotations

import json
import traceback
from collections.abc import Mapping
from typing import Any

from replearn.errors import ReplearnError
from replearn.runs.history import History
from replearn.runs.simulate import DivergenceError
from replearn.sweep.files import FileBundle, localise
from replearn.sweep.store import METRICS


def run_one(
    config_data: Mapping[str, Any],
    files: FileBundle | None = None,
    contents: Mapping[str, bytes] | None = None,
) -> dict[str, Any]:
    """Run one config (its :meth:`~replearn.runs.config.RunConfig.to_dict` form) on a worker.

    ``files``: the files the config names, shipped with the task, and ``contents`` their
    bytes by sha256 (:mod:`replearn.sweep.files`): the run reads this worker's copies, and
    the outcome names the files as the client does.

    Returns:
        The outcome: status, error type and text (None on success), the traceback of an
        exception, the number of finished trials, the per-trial figures (lists) and
        ``ratio_last_first`` (last trial's RMS error over the first's).
    """
    from replearn.runs.api import execute
    from replearn.runs.config import RunConfig

    local = None
    try:
        if files is not None and files.files:
            local = localise(config_data, files, contents or {})
            config_data = local.config_data
        outcome = outcome_of(execute(RunConfig.from_dict(config_data)))
    except Exception as exc:
        outcome = outcome_of(exc.history if isinstance(exc, DivergenceError) else None, exc)
    return local.restore(outcome) if local is not None else outcome


def outcome_of(history: History | None, exc: BaseException | None = None) -> dict[str, Any]:
    """The outcome (:func:`run_one`'s) of a run's History and the error that ended it.

    ``status`` is the History's (:class:`~replearn.runs.history.RunStatus`: 'complete',
    'stopped', ...) for a run that ended without an error, else 'error' (a ReplearnError)
    or 'exception' (anything else).
    """
    outcome: dict[str, Any] = {"error_type": None, "error": None, "traceback": None}
    if exc is None:
        assert history is not None
        outcome["status"] = history.status.value
    elif isinstance(exc, ReplearnError):
        outcome.update(
            status="error", error_type=type(exc).__name__, error=" ".join(str(exc).split())
        )
    else:  # a bug: kept in the row, with where it happened
        outcome.update(
            status="exception",
            error_type=type(exc).__name__,
            error=f"{type(exc).__name__}: {exc}",
            traceback="".join(traceback.format_exception(exc)),
        )
    entries = [s.to_dict() for s in history.summaries] if history is not None else []
    outcome["trials_done"] = len(entries)
    outcome["metrics"] = {
        k: [m.get(k) for m in entries] if any(k in m for m in entries) else None for k in METRICS
    }
    rms = [m["rms_error"] for m in entries]
    outcome["ratio_last_first"] = rms[-1] / rms[0] if rms and rms[0] > 0 else None
    extras = [{k: v for k, v in m.items() if k not in METRICS} for m in entries]
    outcome["trial_extras"] = json.dumps(extras, default=_plain) if any(extras) else None
    return outcome


def _plain(value: Any) -> Any:
    """numpy values and arrays as JSON keeps them; anything else as its text."""
    return value.tolist() if hasattr(value, "tolist") else str(value)


def _failure(exc: BaseException) -> dict[str, Any]:
    """The outcome of a task that the cluster could not run (a worker died, ...)."""
    return {
        "status": "exception",
        "error_type": type(exc).__name__,
        "error": f"{type(exc).__name__}: {' '.join(str(exc).split())}",
        "traceback": "".join(traceback.format_exception(exc)),
        "trials_done": 0,
        "metrics": {},
    }
