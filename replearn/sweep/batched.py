"""A sweep's runs that batch (:mod:`replearn.runs.batch`), grouped into tasks of many runs.

:func:`plan` groups the pending runs by :func:`replearn.runs.batch.batch_key` and cuts each
group into tasks of at most ``size`` runs (fewer, some :data:`TASKS_PER_WORKER` per
worker, when the group is large enough: a task has at least :data:`MIN_BATCH` runs, or the
group's share of a worker); a run that does not batch is a task of its own.
:func:`run_group` is the task of a group: one :func:`replearn.runs.batch.simulate_batch`, one
outcome per run, the outcome :func:`replearn.sweep.outcome.run_one` makes of that run alone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from replearn.sweep.files import FileBundle

#: a small group is cut into about this many tasks per worker (a large one into ``size``).
TASKS_PER_WORKER = 4
#: the fewest runs a task of a group gets while every worker still has one: a smaller batch
#: pays little for its Python per sample (docs/readings.md, replearn.runs.batch).
MIN_BATCH = 16


def plan(todo: Sequence[Any], size: int, workers: int = 1) -> list[list[Any]]:
    """The tasks: lists of sweep runs (``.config``), a batch or a single run each."""
    from replearn.runs.batch import group_runs

    if size <= 1:
        return [[run] for run in todo]
    groups, alone = group_runs([run.config for run in todo])
    tasks = [[todo[i]] for i in alone]
    for group in groups:
        if len(group) == 1:
            tasks.append([todo[group[0]]])
            continue
        # Up to ``size`` runs, but some TASKS_PER_WORKER tasks per worker for a large group:
        # the rows keep coming as the sweep goes (a kill loses at most a task per worker);
        # not below MIN_BATCH runs unless that would leave a worker without a task.
        share = math.ceil(len(group) / (TASKS_PER_WORKER * max(1, workers)))
        each = math.ceil(len(group) / max(1, workers))  # one task per worker
        chunk = max(2, min(size, max(share, min(MIN_BATCH, each))))
        for start in range(0, len(group), chunk):
            tasks.append([todo[i] for i in group[start : start + chunk]])
    tasks.sort(key=lambda task: task[0].index)  # the spec's order, as the single runs go
    return tasks


def run_group(
    configs_data: Sequence[Mapping[str, Any]],
    dynamics: str = "loop",
    files: Sequence[FileBundle] | None = None,
    contents: Mapping[str, bytes] | None = None,
) -> list[dict[str, Any]]:
    """Run configs of one batch group (their ``to_dict`` forms) on a worker; an outcome each.

    Should the batch itself fail (not a run's own error: those are the run's outcome), the
    runs are made one at a time instead. ``dynamics``: :func:`replearn.runs.batch.run_batch`'s.
    ``files`` (a bundle per config) and ``contents``: the files shipped with the task, as
    :func:`replearn.sweep.outcome.run_one` takes them.
    """
    from replearn.runs.batch import simulate_batch
    from replearn.runs.config import RunConfig
    from replearn.sweep.files import localise
    from replearn.sweep.outcome import outcome_of, run_one

    bundles = list(files) if files is not None else [FileBundle()] * len(configs_data)
    try:
        local = [localise(d, b, contents or {}) for d, b in zip(configs_data, bundles, strict=True)]
        configs = [RunConfig.from_dict(x.config_data) for x in local]
        outcomes = simulate_batch(configs, dynamics=dynamics)
    except Exception:
        return [run_one(d, b, contents) for d, b in zip(configs_data, bundles, strict=True)]
    return [x.restore(outcome_of(o.history, o.error)) for x, o in zip(local, outcomes, strict=True)]
