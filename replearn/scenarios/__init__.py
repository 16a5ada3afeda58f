"""Scenarios: what ``--constraint``, ``--wall`` and ``--flexible`` describe, built on a robot.

The kinds of plant, their flags and builders are one table, :mod:`replearn.scenarios.kinds`;
the text grammar is :mod:`replearn.scenarios.grammar`; the starts and paths on a surface
:mod:`~replearn.scenarios.surface`, on a wall :mod:`~replearn.scenarios.wall`; the plants
themselves (:mod:`replearn.plants`) hold dynamics only.
"""

from __future__ import annotations

from replearn.scenarios.kinds import (
    ARM_TRAJECTORY,
    DEFAULT_DURATION,
    KINDS,
    PLANT_KEYS,
    WRAPPERS,
    PlantKind,
    chosen_kind,
    default_duration,
    make_setup,
    plant_kind,
    trajectory_for,
)
from replearn.scenarios.setup import Setup

__all__ = [
    "ARM_TRAJECTORY",
    "DEFAULT_DURATION",
    "KINDS",
    "PLANT_KEYS",
    "WRAPPERS",
    "PlantKind",
    "Setup",
    "chosen_kind",
    "default_duration",
    "make_setup",
    "plant_kind",
    "trajectory_for",
]
