"""The module paths of replearn 0.1, kept for one version: importing one warns and gives the new.

``import replearn.trajectory`` still works and returns :mod:`replearn.motion.trajectory` (the
same module object, so classes and pickles agree), with a ``DeprecationWarning`` naming the
new path. The table is the one place that says where each module went.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from types import ModuleType

#: old dotted path (below ``replearn.``) -> new one. A package's submodules follow it.
MOVED: dict[str, str] = {
    "adapters": "controllers.adapters",
    "api": "runs.api",
    "batch": "runs.batch",
    "check": "runs.check",
    "config": "runs.config",
    "constraints": "model.constraints",
    "filters": "controllers.qfilter",
    "flags": "cli.flags",
    "frozen": "controllers.frozen",
    "gains": "model.gains",
    "history": "runs.history",
    "identify": "analysis.identify",
    "ik": "model.ik",
    "integrators": "plants.integrators",
    "learning": "runs.loop",
    "loading": "model.loading",
    "memory": "controllers.memory",
    "metrics": "core.trial",
    "motion_files": "motion.files",
    "motion_limits": "motion.limits",
    "offline": "runs.offline",
    "outputs": "runs.outputs",
    "planar_arm": "model.planar_arm",
    "qfilter": "controllers.qfilter",
    "reduced_form": "model.reduced_form",
    "reference": "motion.reference",
    "robot": "model.robot",
    "simulate": "runs.simulate",
    "sweep.command": "cli.sweep",
    "timing": "motion.timing",
    "trajectory": "motion.trajectory",
    "trial": "core.trial",
    "trial_model": "analysis.trial_model",
    "urdf_check": "model.urdf_check",
    "viz.meshcat_view": "viz",
}


def new_name(fullname: str) -> str | None:
    """The module that an old ``replearn.*`` path now names, or None if it did not move."""
    if not fullname.startswith("replearn."):
        return None
    rest = fullname[len("replearn.") :]
    for old in sorted(MOVED, key=len, reverse=True):
        if rest == old or rest.startswith(old + "."):
            return "replearn." + MOVED[old] + rest[len(old) :]
    return None


class _Alias(importlib.abc.Loader):
    def __init__(self, target: str) -> None:
        self.target = target
        self.spec: importlib.machinery.ModuleSpec | None = None

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        warnings.warn(
            f"'{spec.name}' moved to '{self.target}'; import it from there "
            "(the old path goes in replearn 0.3).",
            DeprecationWarning,
            stacklevel=2,
        )
        module = importlib.import_module(self.target)
        self.spec = module.__spec__
        return module

    def exec_module(self, module: ModuleType) -> None:
        """Nothing to run: the module is the new one; it keeps its own spec."""
        module.__spec__ = self.spec


class _MovedFinder(importlib.abc.MetaPathFinder):
    def find_spec(
        self, fullname: str, path: object = None, target: object = None
    ) -> importlib.machinery.ModuleSpec | None:
        new = new_name(fullname)
        if new is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, _Alias(new))


def install() -> None:
    """Put the finder of old paths on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _MovedFinder())
