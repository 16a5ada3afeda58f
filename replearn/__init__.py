"""replearn: repetitive (iterative) learning control of robot manipulators from any URDF.

The public names below are imported when first used (``replearn.run``, ``replearn.RunConfig``,
...), so ``import replearn`` and the command line's ``--version`` and ``--help`` do not load
Pinocchio, the laws and the viewer.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from replearn import _compat
from replearn._version import __version__
from replearn.errors import ReplearnError, ReplearnWarning

_compat.install()

#: public name -> the module that defines it.
_LAZY = {
    "DivergenceError": "replearn.runs.simulate",
    "History": "replearn.runs.history",
    "MeasurementNoise": "replearn.runs.simulate",
    "PlantConfig": "replearn.runs.config",
    "Robot": "replearn.model.robot",
    "RunConfig": "replearn.runs.config",
    "RunInterrupted": "replearn.runs.history",
    "RunStatus": "replearn.runs.history",
    "Trajectory": "replearn.motion.trajectory",
    "Trial": "replearn.core.trial",
    "TrialSettings": "replearn.runs.simulate",
    "TrialSummary": "replearn.core.trial",
    "learn": "replearn.runs.loop",
    "load_config": "replearn.runs.config",
    "load_robot": "replearn.model.loading",
    "run": "replearn.runs.api",
    "run_trial": "replearn.runs.simulate",
}

if TYPE_CHECKING:
    from replearn.core.trial import Trial, TrialSummary
    from replearn.model.loading import load_robot
    from replearn.model.robot import Robot
    from replearn.motion.trajectory import Trajectory
    from replearn.runs.api import run
    from replearn.runs.config import PlantConfig, RunConfig, load_config
    from replearn.runs.history import History, RunInterrupted, RunStatus
    from replearn.runs.loop import learn
    from replearn.runs.simulate import DivergenceError, MeasurementNoise, TrialSettings, run_trial


def __getattr__(name: str) -> Any:
    """A public name, imported from its module on first use."""
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'replearn' has no attribute '{name}'")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "DivergenceError",
    "History",
    "MeasurementNoise",
    "PlantConfig",
    "ReplearnError",
    "ReplearnWarning",
    "Robot",
    "RunConfig",
    "RunInterrupted",
    "RunStatus",
    "Trajectory",
    "Trial",
    "TrialSettings",
    "TrialSummary",
    "__version__",
    "learn",
    "load_config",
    "load_robot",
    "run",
    "run_trial",
]
