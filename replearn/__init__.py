"""replearn: repetitive (iterative) learning control of robot manipulators from any URDF."""

from replearn.api import run
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.history import History
from replearn.learning import learn
from replearn.loading import load_robot
from replearn.robot import Robot
from replearn.simulate import DivergenceError, MeasurementNoise, TrialSettings, run_trial
from replearn.trajectory import Trajectory
from replearn.trial import Trial

__all__ = [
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
