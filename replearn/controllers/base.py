"""The one small interface every controller implements."""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable, Hashable, Sequence
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from replearn.analysis.frozen import Frozen, NotCheckable, Operator
from replearn.core.task import Task
from replearn.core.trial import LawRecord, Trial
from replearn.errors import ReplearnError
from replearn.model.robot import Robot
from replearn.options import Options
from replearn.options import Options as OptionsBase
from replearn.plants.base import Measurement, Plant
from replearn.plants.rigid import RigidPlant

if TYPE_CHECKING:
    pass


class BatchCommand:
    """The command of several laws of one class at one sample, for runs made in lockstep.

    :meth:`Controller.batched` makes one for each trial, once every law has started it
    (:meth:`Controller.start_trial`); :mod:`replearn.runs.batch` then calls :meth:`command`
    at every sample with the measurements of all runs. This one asks each law's own
    :meth:`Controller.command` in turn, so that any law runs in a batch exactly as alone.
    """

    def __init__(self, laws: Sequence[Controller]) -> None:
        self.laws = list(laws)

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """(feedback, feedforward), each (B, dof), from the (B, ...) arrays of ``y``."""
        fb: np.ndarray | None = None
        ff: np.ndarray | None = None
        for b, law in enumerate(self.laws):
            f, g = law.command(i, row(y, b))
            if fb is None or ff is None:
                fb = np.empty((len(self.laws), f.size))
                ff = np.empty((len(self.laws), g.size))
            fb[b], ff[b] = f, g
        assert fb is not None and ff is not None
        return fb, ff


#: what laws' resets computed, by what it depends on (:func:`shared`); at most SHARED_KEEP
#: results and SHARED_BYTES bytes (the oldest go first).
_SHARED: dict[Hashable, np.ndarray] = {}
SHARED_KEEP = 16
SHARED_BYTES = 64 * 2**20
_SHARED_LOCK = threading.Lock()  # runs in threads (a Dask worker's) share the table


def along_key(model: Robot | None, *arrays: np.ndarray) -> bytes:
    """A digest of a nominal model (its whole pin.Model, as text) and of arrays (a motion)."""
    h = hashlib.sha256(b"" if model is None else model.model.saveToString().encode())
    for a in arrays:
        h.update(str(a.shape).encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.digest()


def shared(key: Hashable, compute: Callable[[], np.ndarray]) -> np.ndarray:
    """``compute()`` once per ``key`` in this process, a copy of it each time.

    For a law's reset along the motion (N mass matrices, the inverse dynamics): runs of one
    nominal model and one motion (a batch, a sweep's worker) compute it once. ``key`` holds
    everything the result depends on (:func:`along_key`): the result is the same bytes.
    """
    with _SHARED_LOCK:
        found = _SHARED.get(key)
    if found is None:
        found = np.array(compute())
        if found.nbytes <= SHARED_BYTES:
            with _SHARED_LOCK:
                held = sum(a.nbytes for a in _SHARED.values())
                while _SHARED and (
                    len(_SHARED) >= SHARED_KEEP or held + found.nbytes > SHARED_BYTES
                ):
                    held -= _SHARED.pop(next(iter(_SHARED))).nbytes
                _SHARED[key] = found
    return found.copy()


def row(y: Measurement, b: int) -> Measurement:
    """Run ``b``'s measurement of a batch's (B, ...) measurement."""
    return rows(y, b)


def rows(y: Measurement, index: int | np.ndarray) -> Measurement:
    """The measurement of one run (an int) or of some runs (an index array) of a batch's."""

    def pick(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else a[index]

    return Measurement(y.q[index], y.v[index], pick(y.motor_q), pick(y.motor_v), pick(y.force))


def stacked(arrays: Sequence[np.ndarray]) -> np.ndarray:
    """Per-run tables (N, ...) as one (N, B, ...), or (N, 1, ...) where all runs share one."""
    first = arrays[0]
    if all(a is first or np.array_equal(a, first) for a in arrays[1:]):
        return first[:, None]
    return np.ascontiguousarray(np.stack(arrays, axis=1))
@dataclasses.dataclass(frozen=True)
class RFeedback:
    """The two-mode laws' feedback on r, in place of the PD, and the table's update per sample.

    e_i = q_i - q_ref,i and r_i = (q'_i - q'_ref,i) + lam e_i (4.12); fb_i = -gain r_i -
    beta r_i (e_i . e_i) (4.25), e . e summed as numpy's ``e @ e`` (a compiled trial runs
    it only where its library sums it so: ``_Library.dot_form`` in
    :mod:`replearn.runs.compiled`); and learnt_i = table_i - learn r_i (4.27), which the
    trial writes into ``learnt`` at every sample it takes.

    Attributes:
        lam: (dof,), 1/s.
        gain: (dof,), N m s/rad: the feedback gain on r.
        beta: (dof,), N m s/rad^3: the robust term's gain (0: none).
        learn: (dof,), N m s/rad: the learning gain of the update.
        learnt: (N, dof), N m: the law's own array the trial writes table_i - learn r_i into.
    """

    lam: np.ndarray
    gain: np.ndarray
    beta: np.ndarray
    learn: np.ndarray
    learnt: np.ndarray


@dataclasses.dataclass(frozen=True)
class TableCommand:
    """A law's whole command within one trial, as data (what a compiled trial runs).

    fb_i = -kp (q_i - q_ref,i) - kd (q'_i - q'_ref,i) (the PD of (2.16); 0 where
    ``feedback`` is False) and ff_i = table_i. With ``model``, computed torque on that
    robot (8.8): fb_i = M(q_i) pd_i and ff_i = M(q_i) table_i + C(q_i, q'_i) q'_i + g(q_i),
    pd_i the PD above. With ``feedforward_limit`` e: ff_i clipped to [-e - fb_i, e - fb_i].
    With ``r_feedback``, its feedback on r in place of the PD (and its update written).

    Attributes:
        kp, kd: PD gains per joint (dof,) (with ``r_feedback``, its linear part's
            gain lam and gain, not used by the trial).
        q_ref, v_ref: what the PD tracks, (N + 1, dof) (rad, rad/s).
        table: the per-sample term (N, dof): a torque (N m), or with ``model`` an
            acceleration (rad/s^2).
        exact: the law's :meth:`Controller.command` computes these in this order, so a
            compiled trial is its Python trial to the bit; False: the same quantities by
            other arithmetic (a matrix product), equal within rounding.
    """

    kp: np.ndarray
    kd: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    table: np.ndarray
    feedback: bool = True
    model: Robot | None = None
    feedforward_limit: np.ndarray | None = None
    exact: bool = True
    r_feedback: RFeedback | None = None


class PDTable(BatchCommand):
    """Batched u_fb = -kp (q - q_d(t_i)) - kd (q' - q_d'(t_i)) (2.16), u_ff = a table's row i.

    The batch of every law that declares its command as a plain :class:`TableCommand` (pd,
    pd-feedforward, the feedforward ILC laws, neural after its first trial): gains (B, dof),
    desired motions and tables (N, dof) per run, stacked once per trial.
    """

    @classmethod
    def of(cls, laws: Sequence[Controller], commands: Sequence[TableCommand]) -> PDTable:
        """The batch of ``laws`` from their declarations (one each, PD plus a table)."""
        return cls(
            laws,
            np.stack([c.kp for c in commands]),
            np.stack([c.kd for c in commands]),
            [c.q_ref for c in commands],
            [c.v_ref for c in commands],
            [c.table for c in commands],
            feedback=np.array([c.feedback for c in commands]),
        )

    def __init__(
        self,
        laws: Sequence[Controller],
        kp: np.ndarray,
        kd: np.ndarray,
        q: Sequence[np.ndarray],
        v: Sequence[np.ndarray],
        table: Sequence[np.ndarray] | None,
        feedback: np.ndarray | None = None,
    ) -> None:
        """``table`` None: no feedforward; ``feedback``: (B,) False where a run has no PD."""
        super().__init__(laws)
        self.kp, self.kd = kp, kd
        self.q, self.v = stacked(q), stacked(v)
        self.table = None if table is None else stacked(table)
        self.zeros = np.zeros(kp.shape)
        self.off = None if feedback is None or feedback.all() else ~feedback

    def command(self, i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """(feedback, feedforward), (B, dof) each."""
        fb = -self.kp * (y.q - self.q[i]) - self.kd * (y.v - self.v[i])
        if self.off is not None:
            fb[self.off] = 0.0
        if self.table is None:
            return fb, self.zeros
        ff = self.table[i]
        return fb, ff if ff.shape == fb.shape else np.broadcast_to(ff, fb.shape)


class Controller(ABC):
    """A learning controller: feedback now, memory from the last trial.

    The trial loop calls :meth:`reset` once, then for each trial :meth:`start_trial`, then
    :meth:`command` at every sample, then :meth:`learn` with the finished trial. Classic ILC
    laws work in ``learn`` (between trials); adaptive laws in ``command`` (within a trial);
    the two-mode laws in both. Runs made in lockstep (:mod:`replearn.runs.batch`) ask
    :meth:`batched` for the command of all their laws of one class at once instead.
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
    #: ``plants`` (no adapter carries it elsewhere; :func:`replearn.controllers.adapters.refusal`).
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
    memory_fields: ClassVar[tuple[str, ...]] = ()
    #: why ``replearn check`` cannot check this law, where it cannot (one line). A checkable
    #: law implements :meth:`learning_map` and :meth:`frozen_map` instead.
    not_checkable: ClassVar[str] = (
        "its update is not a linear map of the last trial that replearn knows "
        "(adaptive within the trial, or nonlinear in the error)"
    )

    options: OptionsBase
    task: Task

    def __init__(self, options: OptionsBase | None = None, **values: Any) -> None:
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

    @classmethod
    def batched(cls, laws: Sequence[Controller]) -> BatchCommand:
        """The command of ``laws`` (each of this class, each started on the trial) as one.

        Called once per trial, after every law's :meth:`start_trial`. The default,
        :class:`BatchCommand`, asks each law's :meth:`command`; a law overrides it with the
        same arithmetic over (B, dof) arrays (gains and tables stacked once per trial), which
        must give its single run's numbers to the bit, and whatever the law writes in
        :meth:`command` must be written for every law as there. Laws whose declaration
        (:meth:`table_command`) is an exact PD plus a table batch it as :class:`PDTable`.
        """
        commands = [law.table_command() for law in laws]
        plain = [c for c in commands if c is not None and c.exact]
        if len(plain) == len(commands) and all(
            c.model is None and c.feedforward_limit is None and c.r_feedback is None
            for c in plain
        ):
            return PDTable.of(laws, plain)
        return BatchCommand(laws)

    def learn(self, trial: Trial) -> None:
        """Update the memory from a finished trial (between trials)."""

    @property
    def teaching(self) -> bool:
        """Whether the trial under way (or just ended) is a teacher's, not the law's memory's.

        The neural laws' first trial (before their network is trained) is; the trial loop's
        supervisor compares only the law's own trials with each other. False by default.
        """
        return False

    def back_off(self, factor: float) -> bool:
        """Multiply the law's learning gain by ``factor`` (in (0, 1)) from now on.

        The trial loop's supervisor (:mod:`replearn.runs.supervisor`) calls it after a trial
        got worse, once it has put back the best trial's memory (:meth:`load_memory`); which
        gain that is, is the law's to say (its docstring). Returns False where the law has no
        learning gain to lower (the default): the supervisor then stops its learning.
        """
        return False

    def learning_map(self, task: Task) -> tuple[Operator, Operator]:
        """(T, T^T): the law's update of its feedforward on the nominal trial model.

        u_{k+1} - u* = T (u_k - u*) on the linearised nominal model along the motion, with
        T^T its adjoint, each a map of a (steps, dof) array; the law is reset on ``task``
        first. What ``replearn check --exact`` runs its power iteration on. Where
        ``task.plant_model`` is set (the check's band), the plant's trial model is of that
        robot while the law's gains and its own model stay those of ``task.model``.

        Raises:
            NotCheckable: the law has no linear learning map (:attr:`not_checkable` says why).
        """
        raise NotCheckable(self.not_checkable)

    def frozen_map(self, task: Task, indices: np.ndarray, fresh: bool = True) -> Frozen:
        """The law's learning map frozen in time at the samples ``indices``.

        ``fresh``: the law has not been reset on ``task`` (each law resets itself where it
        needs to); False: :meth:`learning_map` has just reset it. What ``replearn check``
        computes its fast figures from.

        Raises:
            NotCheckable: as :meth:`learning_map`.
        """
        raise NotCheckable(self.not_checkable)

    def table_command(self) -> TableCommand | None:
        """This trial's command as data, where it is PD plus a table (after :meth:`start_trial`).

        What :mod:`replearn.runs.compiled` runs in place of :meth:`command` at every sample;
        a law declares it only where its command is exactly that. None (the default): the
        command does more (adapts within the trial, reads a force).
        """
        return None

    def record(self) -> LawRecord:
        """What the law records of the trial at its end (:class:`~replearn.core.trial.LawRecord`).

        Its figures, the samples its force figures are over, and in a subclass of its own the
        series it keeps (two-mode's S_hat, the flexible law's estimates).
        """
        return LawRecord()

    @property
    def keeps_memory(self) -> bool:
        """Whether the law learns something to keep between trials (:attr:`memory_fields`)."""
        return bool(type(self).memory_fields)

    def memory_state(self) -> dict[str, np.ndarray]:
        """What the law has learnt, as arrays by name (the attributes of :attr:`memory`).

        An array is copied; a number or a switch becomes a 0-d array; None is kept as the
        key ``NAME/none``; an object with ``state()`` (a network) gives ``NAME/KEY`` arrays.

        Raises:
            ReplearnError: the law names no memory (it learns nothing to keep).
        """
        names = type(self).memory_fields
        if not self.keeps_memory:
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
        for name in type(self).memory_fields:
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
