"""replearn: repetitive (iterative) learning control of robot manipulators from any URDF."""

from replearn import _compat
from replearn._version import __version__
from replearn.core.trial import Trial, TrialSummary
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.model.loading import load_robot
from replearn.model.robot import Robot
from replearn.motion.trajectory import Trajectory
from replearn.runs.api import run
from replearn.runs.config import PlantConfig, RunConfig, load_config
from replearn.runs.history import History, RunInterrupted, RunStatus
from replearn.runs.loop import learn
from replearn.runs.simulate import DivergenceError, MeasurementNoise, TrialSettings, run_trial

_compat.install()


__all__ = [
    "PlantConfig",
    "RunConfig",
    "__version__",
    "load_config",
    "DivergenceError",
    "History",
    "MeasurementNoise",
    "ReplearnError",
    "ReplearnWarning",
    "Robot",
    "RunInterrupted",
    "RunStatus",
    "Trajectory",
    "Trial",
    "TrialSettings",
    "TrialSummary",
    "learn",
    "load_robot",
    "run",
    "run_trial",
]
