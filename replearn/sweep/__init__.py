"""Sweeps: many runs at once, on this machine or a Dask cluster, with nothing lost.

``replearn sweep SPEC.toml --out results.parquet`` (or :func:`run_sweep`) runs every
config of a spec (:mod:`replearn.sweep.spec`) as a Dask task and writes a row per finished
run into a Parquet folder (:mod:`replearn.sweep.store`); a killed sweep started again runs
only the missing runs. The files the runs read travel with the tasks
(:mod:`replearn.sweep.files`): workers need only replearn. Needs the ``sweep`` extra
(``pip install replearn[sweep]``: dask distributed, pyarrow); the names below are imported
when first used, so ``replearn --help`` works without it.
"""

from __future__ import annotations

import importlib
from typing import Any

_NAMES = {
    "SweepResult": "replearn.sweep.runner",
    "open_sweep": "replearn.sweep.runner",
    "run_one": "replearn.sweep.outcome",
    "run_sweep": "replearn.sweep.runner",
    "plot_sweep": "replearn.sweep.plot",
    "Run": "replearn.sweep.spec",
    "SweepSpec": "replearn.sweep.spec",
    "load_spec": "replearn.sweep.spec",
    "run_key": "replearn.sweep.spec",
}

__all__ = sorted(_NAMES)


def __getattr__(name: str) -> Any:
    if name not in _NAMES:
        raise AttributeError(f"module 'replearn.sweep' has no attribute '{name}'")
    return getattr(importlib.import_module(_NAMES[name]), name)
