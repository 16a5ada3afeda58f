"""The compiled trial: run_trial's loop in one C++ call, for a law whose command is a table.

A law that declares its within-trial command as data
(:meth:`~replearn.controllers.base.Controller.table_command`: PD feedback plus a per-sample
table, or computed torque on a model, or two-mode's feedback on r plus its table with the
update (4.27) stored) on the rigid plant, without sensor noise, delays or
encoder rounding, runs its trial in ``compiled_trial.cpp`` beside this file: RK4 (or
semi-implicit Euler) of Pinocchio's own ``aba`` from libpinocchio (the code ``pin.aba`` runs),
the command, the clipping and the storing in one call. The robot goes over as its pin.Model's
text archive (``Model.saveToString``). Everything else runs in Python (run_trial).

The library is built at first use with the machine's C++ compiler against the pin wheel's
headers and Eigen's (``pip install 'replearn[compiled]'`` brings Eigen), into
``$XDG_CACHE_HOME/replearn`` (``~/.cache/replearn``), named by a hash of the source, the flags and
Pinocchio's version; a lock keeps two processes from building it at once. Where it cannot be
had, the Python loop runs and says why once (a ReplearnWarning).

Readings, our choices and what was measured: ``docs/readings.md`` (replearn.runs.compiled).
"""

from __future__ import annotations

import ctypes
import fcntl
import hashlib
import os
import shutil
import subprocess
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import pinocchio as pin

from replearn.controllers.base import Controller, TableCommand
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.motion.trajectory import Trajectory
from replearn.plants.base import Plant
from replearn.plants.rigid import RigidPlant

#: the C++ source of the compiled trial (shipped with the package).
SOURCE = Path(__file__).with_name("compiled_trial.cpp")
#: the compiler's flags. No -march=native: Eigen's alignment must be the pin wheel's (its
#: Model and Data are built by libpinocchio); -ffp-contract=off: no fused multiply-add,
#: so the arithmetic is numpy's operation for operation.
FLAGS = (
    "-std=c++17", "-O3", "-DNDEBUG", "-ffp-contract=off", "-fPIC", "-shared",
    "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
    "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
)  # fmt: skip
EXTRA = "pip install 'replearn[compiled]'"

_double_p = ctypes.POINTER(ctypes.c_double)


@dataclass(frozen=True)
class Toolchain:
    """What the build needs: a C++ compiler, Pinocchio's prefix (headers, libraries), Eigen."""

    compiler: str
    prefix: Path
    eigen: Path

    def command(self, out: Path) -> list[str]:
        """The compiler's command line that builds the library at ``out``."""
        lib = self.prefix / "lib"
        return [
            self.compiler, *FLAGS, f"-I{self.prefix / 'include'}", f"-I{self.eigen}",
            str(SOURCE), "-o", str(out), f"-L{lib}", "-lpinocchio_default",
            "-lboost_serialization", f"-Wl,-rpath,{lib}",
        ]  # fmt: skip


def cache_dir() -> Path:
    """Where the built library is kept: $XDG_CACHE_HOME/replearn, else ~/.cache/replearn."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "replearn"


def library_name() -> str:
    """The library's file name: a hash of the source, flags, Pinocchio's version and place."""
    h = hashlib.sha256(SOURCE.read_bytes())
    h.update(" ".join(FLAGS).encode())
    h.update(f"{pin.__version__} {pinocchio_prefix()}".encode())
    return f"trial-{h.hexdigest()[:16]}.so"


def pinocchio_prefix() -> Path:
    """The install prefix of the imported Pinocchio (lib/pythonX.Y/site-packages/pinocchio)."""
    return Path(pin.__file__).resolve().parents[4]


def toolchain() -> Toolchain | str:
    """What the build needs, or why it cannot be had here (one line)."""
    cxx = os.environ.get("CXX") or "c++"
    compiler = shutil.which(cxx) or (shutil.which("g++") if "CXX" not in os.environ else None)
    if compiler is None:
        return f"no C++ compiler ('{cxx}' is not on PATH; install g++ or set CXX)"
    prefix = pinocchio_prefix()
    header = prefix / "include" / "pinocchio" / "config.hpp"
    lib = prefix / "lib" / "libpinocchio_default.so"
    if not (header.is_file() and lib.is_file()):
        return f"Pinocchio's headers or libpinocchio_default.so are not under {prefix}"
    places = [prefix / "include" / "eigen3"]
    places += [Path(p) / "cmeel.prefix" / "include" / "eigen3" for p in sys.path if p]
    places += [Path("/usr/include/eigen3"), Path("/usr/local/include/eigen3")]
    eigen = next((p for p in places if (p / "Eigen" / "Core").is_file()), None)
    if eigen is None:
        return f"no Eigen headers ({EXTRA} brings them)"
    return Toolchain(compiler, prefix, eigen)


def build(chain: Toolchain, target: Path) -> float:
    """Compile the library to ``target`` (atomically, under a lock); the seconds it took.

    Raises:
        ReplearnError: the compiler failed (the message names its log).
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    with open(target.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if target.is_file():  # another process built it while we waited
            return 0.0
        partial = target.with_suffix(f".{os.getpid()}.part")
        start = time.perf_counter()
        done = subprocess.run(chain.command(partial), capture_output=True, text=True)
        seconds = time.perf_counter() - start
        if done.returncode != 0:
            log = target.with_suffix(".log")
            log.write_text(done.stderr)
            first = next((ln for ln in done.stderr.splitlines() if "error" in ln), "")
            raise ReplearnError(
                f"the compiled trial did not build ({Path(chain.compiler).name} exit "
                f"{done.returncode}: {first.strip()[:160]}); the log is {log}."
            )
        os.replace(partial, target)
    return seconds


class _Library:
    """The loaded library and the robots handed to it (one per model text)."""

    def __init__(self, path: Path) -> None:
        lib = ctypes.CDLL(str(path))
        lib.rl_robot_new.restype = ctypes.c_void_p
        lib.rl_robot_new.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_int]
        lib.rl_robot_free.argtypes = [ctypes.c_void_p]
        lib.rl_trial.restype = ctypes.c_long
        d, i = _double_p, ctypes.c_int
        lib.rl_trial.argtypes = [
            ctypes.c_void_p, ctypes.c_void_p, i, ctypes.c_long, ctypes.c_double, i,
            d, d, d, d, d, i, d, d, d, ctypes.c_double, d, d, d, d, d, d, d, d, d, d, i,
        ]  # fmt: skip
        lib.rl_dots.argtypes = [i, i, ctypes.c_long, d, d]
        lib.rl_batch_new.restype = ctypes.c_void_p
        lib.rl_batch_new.argtypes = [ctypes.POINTER(ctypes.c_void_p), i, i]
        lib.rl_batch_free.argtypes = [ctypes.c_void_p]
        v = ctypes.c_void_p  # the batch's arrays by address (ndarray.ctypes.data)
        lib.rl_batch_step.argtypes = [v, ctypes.c_double, i, v, v, v]
        self.lib = lib
        self.path = path
        self._robots: dict[str, int] = {}
        self._forms: dict[int, int | None] = {}

    def dot_form(self, n: int) -> int | None:
        """The library's summation of e . e that is numpy's ``e @ e`` for n terms, or None.

        0: a product then a sum per term, in order; 1: a fused multiply-add per term, in
        order (what OpenBLAS's ddot does below 16 terms on a machine with FMA). Found once
        per n by comparing both with numpy's on 256 fixed vectors of magnitudes 1e-8..10.
        """
        if n not in self._forms:
            rng = np.random.default_rng(24)
            E = rng.standard_normal((256, n)) * 10.0 ** rng.uniform(-8, 1, (256, n))
            want = np.array([float(e.copy() @ e.copy()) for e in E])
            got = np.empty(len(E))
            found = None
            for form in (0, 1):
                self.lib.rl_dots(form, n, len(E), _p(E), _p(got))
                if np.array_equal(got, want):
                    found = form
                    break
            self._forms[n] = found
        return self._forms[n]

    def robot(self, model: pin.Model) -> int:
        """The library's copy of ``model`` (made once per distinct model)."""
        text = model.saveToString()
        key = hashlib.sha256(text.encode()).hexdigest()
        handle = self._robots.get(key)
        if handle is None:
            if len(self._robots) >= 16:  # payload variation makes a model per trial
                old = next(iter(self._robots))
                self.lib.rl_robot_free(self._robots.pop(old))
            err = ctypes.create_string_buffer(512)
            handle = self.lib.rl_robot_new(text.encode(), err, len(err))
            if not handle:
                why = err.value.decode(errors="replace")
                raise ReplearnError(f"the compiled trial cannot take this model ({why})")
            self._robots[key] = handle
        return handle


#: the loaded library, or why there is none (found once per process).
_state: dict[str, _Library | str] = {}
#: the reasons already said (each once per process).
_said: set[str] = set()


def library() -> _Library | str:
    """The compiled trial's library (built here at first use), or why it cannot be had."""
    if "lib" in _state:
        return _state["lib"]
    chain = toolchain()
    target = cache_dir() / library_name()
    try:
        if not target.is_file():
            if isinstance(chain, str):
                raise ReplearnError(chain)
            sys.stderr.write(f"replearn: building the compiled trial once ({target}) ...\n")
            seconds = build(chain, target)
            sys.stderr.write(f"replearn: built in {seconds:.0f} s.\n")
        found: _Library | str = _Library(target)
    except (ReplearnError, OSError) as exc:
        found = str(exc).rstrip(".")
    _state["lib"] = found
    return found


class _Settings(Protocol):
    """What the compiled trial reads of run_trial's TrialSettings (read-only)."""

    @property
    def compiled(self) -> str: ...
    @property
    def integrator(self) -> str: ...
    @property
    def noise(self) -> object: ...
    @property
    def measure_delay(self) -> int: ...
    @property
    def command_delay(self) -> int: ...
    @property
    def resolution(self) -> float: ...
    @property
    def divergence_limit(self) -> float: ...


def refusal(
    plant: Plant, controller: Controller, settings: _Settings, command: TableCommand | None
) -> str | None:
    """Why this trial does not run compiled (one line), or None if it can."""
    if type(plant) is not RigidPlant:
        return f"the plant is {type(plant).__name__}; only the rigid plant is compiled"
    if command is None:
        return f"the law '{controller.name}' does not declare a PD-plus-table command"
    if settings.noise is not None:
        return "sensor noise is not compiled"
    if settings.measure_delay or settings.command_delay or settings.resolution:
        return "delays and encoder rounding are not compiled"
    if settings.integrator not in ("rk4", "euler"):
        return f"the integrator {settings.integrator} is not compiled"
    return None


def say_once(reason: str) -> None:
    """Warn that the trials run in Python and why, once per process and reason."""
    if reason not in _said:
        _said.add(reason)
        warnings.warn(
            f"the compiled trial is not used: {reason}; the trials run in Python.",
            ReplearnWarning,
            stacklevel=4,
        )


@dataclass(frozen=True)
class Arrays:
    """What a compiled trial stored: run_trial's arrays, and where it diverged.

    Attributes:
        q, v: the state at t_0..t_N, (N + 1, dof).
        u, u_feedback, u_ff: the command applied (clipped), its feedback and feedforward
            parts, (N, dof).
        diverged_at: the sample whose step made the state absurd, or None.
        state: the state after the last step taken, (2 dof,).
    """

    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    u_feedback: np.ndarray
    u_ff: np.ndarray
    diverged_at: int | None
    state: np.ndarray


def compiled_trial(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    settings: _Settings,
    x: np.ndarray,
    effort: np.ndarray | None,
) -> Arrays | None:
    """run_trial's loop in one compiled call, or None where the Python loop runs instead.

    Called by :func:`~replearn.runs.simulate.run_trial` after ``controller.start_trial``,
    with its start state ``x`` and the effort limits it clips at (or None); it makes the
    Trial of the arrays. ``settings.compiled``: 'auto' runs a law's exact declaration (the
    Python trial to the bit) where the library can be had, else says why once (a trial it
    does not cover, e.g. with noise, runs in Python without a word); 'on' runs any
    declaration. Two-mode's |e|^2 runs in 'auto' only where the library sums it as numpy's
    ``e @ e`` does here (:meth:`_Library.dot_form`), else in Python.

    Raises:
        ReplearnError: with 'on', why the trial cannot run compiled.
    """
    mode = settings.compiled
    command = controller.table_command()
    reason = refusal(plant, controller, settings, command)
    if reason is not None:
        if mode == "on":
            raise ReplearnError(f"the compiled trial cannot run this trial: {reason}.")
        return None  # 'auto': settings the compiled trial does not cover run in Python, quietly
    assert command is not None
    if mode == "auto" and not command.exact:
        return None  # within rounding, not to the bit: only where asked ('on')
    lib = library()
    try:
        if isinstance(lib, str):
            raise ReplearnError(lib)
        robot = lib.robot(plant.robot.model)
        model = None if command.model is None else lib.robot(command.model.model)
    except ReplearnError as exc:
        if mode == "on":
            raise ReplearnError(f"the compiled trial cannot run this trial: {exc}.") from None
        say_once(str(exc))
        return None
    n, N, dt = plant.dof, trajectory.steps, trajectory.dt
    _check(command, n, N)
    rf = command.r_feedback
    form = 1
    if rf is not None:
        found = lib.dot_form(n)
        if found is None and mode == "auto":  # within rounding only, as exact=False: say so
            say_once(f"numpy sums e . e over {n} joints in an order the library does not copy")
            return None
        form = 1 if found is None else found
    state = np.array(x, dtype=float)
    Q, V = np.empty((N + 1, n)), np.empty((N + 1, n))
    U, FB, FF = np.empty((N, n)), np.empty((N, n)), np.empty((N, n))
    keep = [np.ascontiguousarray(a, dtype=float) for a in (
        command.q_ref, command.v_ref, command.kp, command.kd, command.table,
    )]  # fmt: skip
    qr, vr, kp, kd, table = keep
    limit = command.feedforward_limit
    limit = None if limit is None else np.ascontiguousarray(limit, dtype=float)
    clip = None if effort is None else np.ascontiguousarray(effort, dtype=float)
    r_gains: list[np.ndarray | None] = [None] * 4
    if rf is not None:
        r_gains = [np.ascontiguousarray(a, dtype=float) for a in (
            rf.lam, rf.gain, rf.beta, rf.learn,
        )]  # fmt: skip
    learnt = None if rf is None else rf.learnt
    at = lib.lib.rl_trial(
        robot, model, n, N, dt, 0 if settings.integrator == "rk4" else 1, _p(state), _p(qr),
        _p(vr), _p(kp), _p(kd), int(command.feedback), _p(table), _p(clip), _p(limit),
        float(settings.divergence_limit), _p(Q), _p(V), _p(U), _p(FB), _p(FF),
        *(_p(a) for a in r_gains), _p(learnt), form,
    )  # fmt: skip
    return Arrays(Q, V, U, FB, FF, None if at < 0 else int(at), state)


def _p(a: np.ndarray | None) -> ctypes._Pointer | None:
    return None if a is None else a.ctypes.data_as(_double_p)


def _check(command: TableCommand, n: int, N: int) -> None:
    """The declaration's shapes fit the trial (a law's bug, not the user's)."""
    shapes = {
        "kp": (np.shape(command.kp), (n,)),
        "kd": (np.shape(command.kd), (n,)),
        "q_ref": (np.shape(command.q_ref)[1:], (n,)),
        "v_ref": (np.shape(command.v_ref)[1:], (n,)),
        "table": (np.shape(command.table), (N, n)),
    }
    for name, (got, want) in shapes.items():
        if got != want:
            raise ReplearnError(f"table_command: {name} has shape {got}, the trial needs {want}.")
    if len(command.q_ref) < N or len(command.v_ref) < N:
        raise ReplearnError(f"table_command: the reference has fewer than {N} samples.")
    if command.model is not None and command.model.dof != n:
        raise ReplearnError("table_command: the model has another number of joints.")
    rf = command.r_feedback
    if rf is None:
        return
    for name in ("lam", "gain", "beta", "learn"):
        if np.shape(getattr(rf, name)) != (n,):
            raise ReplearnError(f"table_command: r_feedback.{name} is not ({n},).")
    a = rf.learnt
    if not (
        a.shape == (N, n) and a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable
    ):
        raise ReplearnError(
            f"table_command: r_feedback.learnt must be a writeable C-ordered ({N}, {n}) float "
            "array (the trial writes into it)."
        )
    if command.model is not None or not command.feedback:
        raise ReplearnError("table_command: r_feedback goes with neither a model nor no feedback.")


class Lockstep:
    """B runs' robots in the library, for the lockstep batch (:mod:`replearn.runs.lockstep`).

    :meth:`step`: one RK4 or semi-implicit Euler step of every run's rigid dynamics (pin.aba
    per run, LOCAL, as :class:`~replearn.plants.rigid.RigidPlant`), the arithmetic of
    lockstep's ``_rk4`` / ``_euler``, in one call for the batch: no Python between the runs.
    Robots whose configuration is their joint coordinates (nq == dof) only. Each distinct
    model (by its text archive) goes over once; the batch owns its copies.
    """

    def __init__(self, lib: _Library, models: Sequence[pin.Model]) -> None:
        self._lib = lib.lib
        self._robots: dict[str, int] = {}
        texts: dict[int, str] = {}  # a model object's text, made once
        keys = [texts.setdefault(id(m), m.saveToString()) for m in models]
        for key in keys:
            if key not in self._robots:
                err = ctypes.create_string_buffer(512)
                handle = self._lib.rl_robot_new(key.encode(), err, len(err))
                if not handle:
                    self.close()
                    why = err.value.decode(errors="replace")
                    raise ReplearnError(f"the compiled batch cannot take this model ({why})")
                self._robots[key] = handle
        handles = (ctypes.c_void_p * len(keys))(*[self._robots[k] for k in keys])
        self.n = models[0].nv
        self.size = len(models)
        self._batch = self._lib.rl_batch_new(handles, len(models), self.n)

    def step(self, x: np.ndarray, u: np.ndarray, dt: float, integrator: str) -> np.ndarray:
        """The states (B, 2 dof) after one step of dt s under the held commands u (B, dof)."""
        x = np.ascontiguousarray(x, dtype=float)
        u = np.ascontiguousarray(u, dtype=float)
        if x.shape != (self.size, 2 * self.n) or u.shape != (self.size, self.n):
            raise ReplearnError(
                f"the compiled batch steps ({self.size}, {2 * self.n}) states under "
                f"({self.size}, {self.n}) commands; got {x.shape} and {u.shape}."
            )
        out = np.empty_like(x)
        self._lib.rl_batch_step(
            self._batch, dt, 0 if integrator == "rk4" else 1, x.ctypes.data, u.ctypes.data,
            out.ctypes.data,
        )  # fmt: skip
        return out

    def close(self) -> None:
        """Free the library's batch and robots."""
        if getattr(self, "_batch", None):
            self._lib.rl_batch_free(self._batch)
            self._batch = None
        for handle in self._robots.values():
            self._lib.rl_robot_free(handle)
        self._robots = {}

    def __del__(self) -> None:
        self.close()


def lockstep(models: Sequence[pin.Model]) -> Lockstep | None:
    """The library's :class:`Lockstep` of these models (one per run), or None.

    None where the library cannot be had (the caller runs Python) or a model is not nq == nv.
    """
    if any(m.nq != m.nv for m in models):
        return None
    lib = library()
    if isinstance(lib, str):
        return None
    try:
        return Lockstep(lib, models)
    except ReplearnError:
        return None
