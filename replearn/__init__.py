"""replearn: repetitive (iterative) learning control of robot manipulators from any URDF."""

from importlib.metadata import PackageNotFoundError, version

from replearn.api import run
from replearn.config import PlantConfig, RunConfig, load_config
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.history import History
from replearn.learning import learn
from replearn.loading import load_robot
from replearn.robot import Robot
from replearn.simulate import DivergenceError, MeasurementNoise, TrialSettings, run_trial
from replearn.trajectory import Trajectory
from replearn.trial import Trial

try:
    __version__ = version("replearn")
except PackageNotFoundError:  # run from a source tree that is not installed
    __version__ = "0+unknown"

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
    "Trajectory",
    "Trial",
    "TrialSettings",
    "learn",
    "load_robot",
    "run",
    "run_trial",
]
