"""The one small interface every controller implements."""

from __future__ import annotations

import dataclasses
import importlib
import json
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar, Union

import numpy as np

from replearn.errors import ReplearnError
from replearn.options import Options
from replearn.plants.base import Measurement, Plant
from replearn.plants.rigid import RigidPlant
from replearn.reference import Reference
from replearn.robot import Robot
from replearn.trajectory import Trajectory
from replearn.trial import Trial

if TYPE_CHECKING:
    from replearn.constraints import Constraint
    from replearn.plants.contact import WallContact
    from replearn.plants.flexible import FlexibleJoints

T = TypeVar("T")


#: what a plant may tell a controller of itself (``Plant.spec``): its joints' springs and
#: motors, its constraint, or its wall; None for a rigid robot.
PlantSpec = Union["FlexibleJoints", "Constraint", "WallContact", None]


@dataclasses.dataclass(frozen=True)
class Task:
    """What a controller is told before the first trial.

    Attributes:
        reference: the desired motion (and force), repeated every trial; a bare
            Trajectory is taken as a reference without force.
        model: the nominal robot the controller believes in (not the true plant).
        plant: what the controller may know of the plant beyond the rigid robot (its
            ``spec``: FlexibleJoints, a Constraint, a WallContact), or None.
    """

    reference: Reference
    model: Robot
    plant: PlantSpec = None

    def __post_init__(self) -> None:
        if isinstance(self.reference, Trajectory):
            object.__setattr__(self, "reference", Reference(self.reference))

    @property
    def trajectory(self) -> Trajectory:
        """The desired motion."""
        return self.reference.trajectory

    @property
    def force(self) -> np.ndarray | None:
        """Desired contact force per sample, N, (steps + 1, m), or None."""
        return self.reference.force

    @property
    def dt(self) -> float:
        """Sample time, s."""
        return self.trajectory.dt

    def plant_spec(self, kind: type[T], law: str, option: str) -> T:
        """The plant's spec of type ``kind``, or a ReplearnError that says how to run ``law``.

        ``option`` is the command-line flag of that kind of plant (``--constraint``).
        """
        if not isinstance(self.plant, kind):
            raise ReplearnError(
                f"controller '{law}' needs the plant's {kind.__name__} in its Task "
                f"(Task(..., plant=...)); run it on such a plant ({option})."
            )
        return self.plant


class Controller(ABC):
    """A learning controller: feedback now, memory from the last trial.

    The trial loop calls :meth:`reset` once, then for each trial :meth:`start_trial`, then
    :meth:`command` at every sample, then :meth:`learn` with the finished trial. Classic ILC
    laws work in ``learn`` (between trials); adaptive laws in ``command`` (within a trial);
    the two-mode laws in both.
    """

    #: what ``--controller`` takes.
    name: ClassVar[str]
    #: one line for ``replearn controllers``: what it is and its thesis equations.
    summary: ClassVar[str]
    #: the plant types this law can drive.
    plants: ClassVar[tuple[type[Plant], ...]] = (RigidPlant,)
    #: plant type -> name of the controller that does this law's job on that type of plant
    #: (``neural`` on a flexible robot is ``neural-flexible``).
    variants: ClassVar[dict[type[Plant], str]] = {}
    #: why the law runs on no other plant (one line), for a law without RigidPlant in
    #: ``plants`` (no adapter carries it elsewhere; :func:`replearn.adapters.refusal`).
    plant_reason: ClassVar[str] = ""
    #: plant types an adapter could carry this law to but that it does not run on, each with
    #: the reason (a property of the law, measured).
    refuses: ClassVar[dict[type[Plant], str]] = {}
    #: the thesis equations this law implements, ranges expanded ("(2.16)", "(2.17)", ...).
    equations: ClassVar[tuple[str, ...]] = ()
    #: where a law is not the thesis's, the literature it comes from (then ``equations``
    #: may be empty).
    source: ClassVar[str] = ""
    #: the law's options: a frozen dataclass declared once (units, defaults, checks).
    Options: ClassVar[type[Options]] = Options
    #: the attributes that ARE what the law has learnt (tables, estimates, a network): what
    #: :meth:`memory_state` saves and :meth:`load_memory` puts back (``--save-memory``).
    memory: ClassVar[tuple[str, ...]] = ()

    options: Options
    task: Task

    def __init__(self, options: Options | None = None, **values: Any) -> None:
        """Take an ``Options`` instance, or the options by keyword (checked by ``Options``)."""
        if options is not None and values:
            raise TypeError("give the options as one Options object or by keyword, not both")
        if options is None:
            options = type(self).Options.from_mapping(values)
        elif not isinstance(options, type(self).Options):
            raise TypeError(
                f"{type(self).__name__} takes {type(self).Options.__name__}, "
                f"not {type(options).__name__}"
            )
        self.options = options

    def reset(self, task: Task) -> None:
        """Forget everything learned and get ready for the first trial of ``task``."""
        self.task = task

    def start_trial(self, index: int) -> None:
        """Get ready for trial ``index`` (1 for the first); weights stay fixed within it."""

    @abstractmethod
    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """The command at sample i from the measurement y: (feedback part, feedforward part).

        The torque applied is their sum (then saturated), held over [t_i, t_{i+1}).
        """

    def learn(self, trial: Trial) -> None:
        """Update the memory from a finished trial (between trials)."""

    def record(self) -> dict[str, Any]:
        """Anything to store in the trial's ``extras`` at its end (e.g. estimates)."""
        return {}

    def memory_state(self) -> dict[str, np.ndarray]:
        """What the law has learnt, as arrays by name (the attributes of :attr:`memory`).

        An array is copied; a number or a switch becomes a 0-d array; None is kept as the
        key ``NAME/none``; an object with ``state()`` (a network) gives ``NAME/KEY`` arrays.

        Raises:
            ReplearnError: the law names no memory (it learns nothing to keep).
        """
        names = type(self).memory
        if not names:
            raise ReplearnError(
                f"controller '{self.name}' keeps no memory between trials (its class names "
                "none in `memory`), so there is nothing to save or load."
            )
        out: dict[str, np.ndarray] = {}
        for name in names:
            value = getattr(self, name)
            if value is None:
                out[f"{name}/none"] = np.zeros(0)
            elif dataclasses.is_dataclass(value) and not isinstance(value, type):
                kind = f"{type(value).__module__}:{type(value).__qualname__}"
                out[f"{name}/record"] = np.array(json.dumps([kind, dataclasses.asdict(value)]))
            elif hasattr(value, "state") and callable(value.state):
                out.update({f"{name}/{k}": np.array(v) for k, v in value.state().items()})
            else:
                out[name] = np.array(value, copy=True)
        return out

    def load_memory(self, state: dict[str, np.ndarray]) -> None:
        """Put back what :meth:`memory_state` gave, after :meth:`reset` (it replaces its start).

        Raises:
            ReplearnError: a name is missing, or an array's shape is not the one reset made
                (a memory of another robot or motion).
        """
        for name in type(self).memory:
            current = getattr(self, name, None)
            if f"{name}/none" in state:
                setattr(self, name, None)
                continue
            parts = {k[len(name) + 1 :]: v for k, v in state.items() if k.startswith(name + "/")}
            if "record" in parts:
                setattr(self, name, _record(str(parts["record"])))
                continue
            if parts and current is not None and hasattr(current, "load_state"):
                current.load_state(parts)
                continue
            if name not in state:
                raise ReplearnError(
                    f"the memory has no '{name}' for controller '{self.name}'; it holds "
                    f"{', '.join(sorted(state)) or 'nothing'}."
                )
            value = np.asarray(state[name])
            if isinstance(current, np.ndarray) and current.shape != value.shape:
                raise ReplearnError(
                    f"the memory's '{name}' of controller '{self.name}' has shape "
                    f"{value.shape}, but this run's is {current.shape} (another robot, "
                    "motion or dt)."
                )
            if value.ndim == 0 and isinstance(current, bool | int | float | np.generic):
                setattr(self, name, type(current)(value.item()))
            elif value.ndim == 0 and not isinstance(current, np.ndarray):
                setattr(self, name, value.item())
            else:
                setattr(self, name, value.astype(float, copy=True))


def _record(text: str) -> Any:
    """A small record of replearn's own (a training report) from its saved JSON."""
    kind, fields = json.loads(text)
    module, _, qualname = kind.partition(":")
    if not module.startswith("replearn."):
        raise ReplearnError(f"a memory holds a record of '{kind}', not one of replearn's.")
    cls = getattr(importlib.import_module(module), qualname)
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()})
