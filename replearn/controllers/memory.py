"""What a law has learnt, in a file: ``--save-memory`` after the last trial, ``--memory`` before.

A memory file is an NPZ archive holding the law's :meth:`~replearn.controllers.base.Controller.
memory_state` arrays (``memory/NAME``), the layout's version, what it was learnt on (law,
robot and its joints, dt, samples, the motion's name and a digest of its positions) and the
RunConfig JSON of the run that made it. Loading refuses a file of another law, robot, motion
or dt with one line that names the difference.

:func:`feedforward_table` is the next trial's feedforward per sample (what a robot's own
controller would play, ``--export-feedforward``), read from the law itself.
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from replearn.controllers.base import Controller
from replearn.errors import ReplearnError
from replearn.fileio import as_path, read_npz, write_atomically
from replearn.model.robot import Robot
from replearn.motion.reference import Reference
from replearn.motion.trajectory import Trajectory
from replearn.plants.base import Measurement, Plant

#: the layout of a memory file.
MEMORY_VERSION = 1


def motion_digest(trajectory: Trajectory) -> str:
    """A short digest of the desired positions (rounded to 1e-9), to tell motions apart."""
    q = np.round(np.asarray(trajectory.q, float), 9) + 0.0
    return hashlib.sha256(q.tobytes()).hexdigest()[:16]


def fingerprint(law: Controller, robot: Robot, trajectory: Trajectory) -> dict[str, Any]:
    """What a memory must match to be used: law, robot, joints, dt, samples, motion."""
    return {
        "controller": law.name,
        "robot": robot.name,
        "joints": list(robot.joint_names),
        "dt": trajectory.dt,
        "samples": int(trajectory.t.size),
        "motion": trajectory.name,
        "motion_digest": motion_digest(trajectory),
    }


def refuse_non_finite(values: Any, what: str) -> None:
    """Refuse to write an array (or a memory's arrays by name) that holds NaN or inf.

    Raises:
        ReplearnError: one line naming what and where.
    """
    arrays = values.items() if isinstance(values, dict) else [("", values)]
    for name, value in arrays:
        a = np.asarray(value)
        if a.dtype.kind in "fc" and not np.all(np.isfinite(a)):
            bad = np.argwhere(~np.isfinite(a))
            at = f" at index {tuple(int(i) for i in bad[0])}" if a.ndim else ""
            part = f" '{name}'" if name else ""
            raise ReplearnError(
                f"{what}: the table{part} holds NaN or inf{at}; refused, nothing is written "
                "(a robot must not play a non-finite table)."
            )


def refuse_over_effort(
    table: np.ndarray, t: np.ndarray, robot: Robot, what: str, fix: str
) -> None:
    """Refuse to write a feedforward table (N, dof) beyond the robot's effort limits.

    A table no robot can play is refused like a NaN one. Joints without a limit (the URDF
    gives none: +inf) are not checked. ``fix`` says how to get a playable table.

    Raises:
        ReplearnError: one line naming the joint, the sample's time (s), the value and the
            limit (N m, or N on a prismatic joint) of the worst excess, and ``fix``.
    """
    limit = np.asarray(robot.limits.effort, float)[: table.shape[1]]
    ratio = np.abs(table) / np.where(np.isfinite(limit), limit, np.inf)
    if not table.size or not np.any(ratio > 1.0 + 1e-9):
        return
    i, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    unit = "N" if robot.prismatic[j] else "N m"
    raise ReplearnError(
        f"{what}: joint {robot.joint_names[j]} at t = {t[i]:.4g} s asks {table[i, j]:.5g} {unit}, "
        f"beyond its effort limit {limit[j]:.5g} {unit}; refused, nothing is written (no robot "
        f"can play it); {fix}."
    )


def save_memory(
    path: str | Path,
    law: Controller,
    robot: Robot,
    trajectory: Trajectory,
    config_json: str = "{}",
    trials: int = 0,
    extra: dict[str, np.ndarray] | None = None,
) -> Path:
    """Write the law's memory, what it matches, and the config that made it (atomically).

    ``extra``: more members by name (``supervision/...``: the supervisor's record between
    rounds of ``replearn learn``), read back by :func:`read_part`.

    Raises:
        ReplearnError: not an .npz name, or the memory holds NaN or inf (nothing that
            cannot be played on a robot is written).
        OSError: the file cannot be written.
    """
    p = Path(path)
    if p.suffix.lower() != ".npz":
        raise ReplearnError(f"--save-memory {path}: a memory file is NPZ; name it *.npz.")
    state = law.memory_state()
    refuse_non_finite(state, f"--save-memory {path}")
    p.parent.mkdir(parents=True, exist_ok=True)
    meta = fingerprint(law, robot, trajectory) | {"trials": trials}
    arrays = {f"memory/{k}": v for k, v in state.items()}
    arrays["version"] = np.array(MEMORY_VERSION)
    arrays["meta"] = np.array(json.dumps(meta))
    arrays["config"] = np.array(config_json)
    for key, value in (extra or {}).items():
        if key in arrays or key.startswith("memory/"):
            raise ValueError(f"an extra member of a memory file cannot be named {key!r}")
        arrays[key] = value
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)  # type: ignore[arg-type]  # the stubs read **arrays as options
    write_atomically(p, buffer.getvalue())
    return p


def read_memory(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any], str]:
    """(state, what it matches, config JSON) of a memory file.

    Read within the data cap of :mod:`replearn.fileio` (512 MB, ``REPLEARN_MAX_DATA_MB``).

    Raises:
        ReplearnError: no such file, too large, not an NPZ archive (a renamed .npy, empty,
            truncated), not a memory file, a newer layout, a ``meta`` that is not a JSON
            table, or a state that is not finite numbers.
    """
    p = as_path(path, "--memory")
    where = f"--memory {p}"
    data = read_npz(p, "--memory", "give a file written by --save-memory")
    if "version" not in data or "meta" not in data:
        raise ReplearnError(
            f"{where}: an NPZ file but not a replearn memory (no 'version' and 'meta'); give "
            "a file written by --save-memory."
        )
    version = data["version"]
    if version.shape != () or version.dtype.kind not in "iu":
        raise ReplearnError(f"{where}: its 'version' is not a whole number; not a memory file.")
    if int(version) != MEMORY_VERSION:
        raise ReplearnError(
            f"{where}: has layout version {int(version)}; this replearn reads {MEMORY_VERSION}."
        )
    texts = {}
    for key in ("meta", "config"):
        value = data.get(key, np.array("{}"))
        if value.shape != () or value.dtype.kind != "U":
            raise ReplearnError(f"{where}: its '{key}' is not text (JSON); write it again.")
        texts[key] = str(value)
    try:
        meta = json.loads(texts["meta"])
    except (ValueError, RecursionError):
        meta = None
    if not isinstance(meta, dict):
        raise ReplearnError(
            f"{where}: its 'meta' is not a JSON table of what it was learnt on (law, robot, "
            "dt, motion); the file was changed: save the memory again."
        )
    state = {}
    for key, value in data.items():
        if not key.startswith("memory/"):
            continue
        name = key[len("memory/") :]
        if name.endswith("/record") and value.dtype.kind == "U":
            state[name] = value
            continue
        if value.dtype.kind not in "biuf":
            raise ReplearnError(
                f"{where}: the memory's '{name}' holds {value.dtype} values, not numbers."
            )
        if not np.all(np.isfinite(value)):
            raise ReplearnError(
                f"{where}: the memory's '{name}' holds NaN or inf; it cannot be played."
            )
        state[name] = value
    return state, meta, texts["config"]


def read_part(path: str | Path, prefix: str) -> dict[str, np.ndarray]:
    """The members of a memory file named ``prefix...``, by the rest of their names.

    Empty where the file has none (a file written without them, by an older replearn). The
    file is not checked as a memory here: :func:`read_memory` does that.

    Raises:
        ReplearnError: no such file, or not an NPZ archive (:func:`replearn.fileio.read_npz`).
    """
    data = read_npz(as_path(path, "--memory"), "--memory", "give a file written by --save-memory")
    return {k[len(prefix) :]: v for k, v in data.items() if k.startswith(prefix)}


def matching_memory(
    path: str | Path, law: Controller, robot: Robot, trajectory: Trajectory
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(state, what it matches) of a memory file learnt by ``law`` on this robot and motion.

    Nothing is loaded: a run checks its ``--memory`` with it before anything runs.

    Raises:
        ReplearnError: a bad file (:func:`read_memory`), or one learnt by another law, on
            another robot, motion or dt, or whose 'trials' is not a whole number >= 0.
    """
    state, meta, _ = read_memory(path)
    want = fingerprint(law, robot, trajectory)
    labels = {
        "controller": "law",
        "robot": "robot",
        "joints": "joints",
        "dt": "dt (s)",
        "samples": "samples per trial",
        "motion": "motion",
        "motion_digest": "motion (its positions differ)",
    }
    for key, label in labels.items():
        have = meta.get(key)
        if key == "dt":
            same = (
                isinstance(have, int | float)
                and not isinstance(have, bool)
                and abs(float(have) - float(want[key])) <= 1e-12 * float(want[key])
            )
        else:
            same = have == want[key]
        if not same:
            raise ReplearnError(
                f"--memory {path}: learnt for {label} {have!r}, but this run has "
                f"{want[key]!r}; give the same {label.split(' (')[0]} or start afresh."
            )
    trials = meta.get("trials", 0)
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 0:
        raise ReplearnError(
            f"--memory {path}: its 'trials' is {trials!r:.40}, not a whole number >= 0; the "
            "file was changed: save the memory again."
        )
    return state, meta


def load_into(
    path: str | Path, law: Controller, robot: Robot, trajectory: Trajectory
) -> dict[str, Any]:
    """Load a memory file into a law that was just reset; returns what the file says of it.

    Raises:
        ReplearnError: the file was learnt by another law, on another robot, motion or dt
            (:func:`matching_memory`), or its state does not fit the law.
    """
    state, meta = matching_memory(path, law, robot, trajectory)
    try:
        law.load_memory(state)
    except (ValueError, TypeError, KeyError, AttributeError, ImportError) as exc:
        raise ReplearnError(
            f"--memory {path}: its state cannot be loaded into {law.name} ({type(exc).__name__}: "
            f"{exc}); the file was changed: save the memory again."
        ) from None
    return meta


def feedforward_table(
    law: Controller, reference: Reference | Trajectory, index: int, plant: Plant | None = None
) -> np.ndarray:
    """The feedforward part of trial ``index``'s command at each sample, (N, dof).

    Read from the law itself, asked for its command on the desired motion (a robot that
    follows it exactly): for a law with a learnt table (pd-feedforward's H, the ILC laws'
    u, two-mode's S_hat) that is the table. With ``plant``, the measurement also holds what
    its sensors read on the desired motion beyond the links (the motors of flexible joints:
    :meth:`~replearn.plants.base.Plant.initial_state` at each sample). The law is then made
    ready for the trial again.
    """
    if isinstance(reference, Trajectory):
        reference = Reference(reference)
    tr, force = reference.trajectory, reference.force
    law.start_trial(index)
    out = np.empty((tr.steps, tr.dof))
    zero = np.zeros(tr.dof)
    for i in range(tr.steps):
        y = Measurement(tr.q[i].copy(), tr.v[i].copy())
        if plant is not None:
            read = plant.measure(plant.initial_state(tr.q[i], tr.v[i], tr.a[i]), zero)
            y = y._replace(motor_q=read.motor_q, motor_v=read.motor_v)
        if force is not None:
            y = y._replace(force=force[i].copy())
        out[i] = law.command(i, y)[1]
    law.start_trial(index)
    return out


def write_table(path: str | Path, t: np.ndarray, table: np.ndarray, joints: list[str]) -> Path:
    """A CSV: ``t`` plus one column per joint name, written atomically.

    The times are the shortest decimals that read back to the same floats (``0.003``, not
    ``0.0030000000000000001``), the values full precision (%.17g).

    Raises:
        ReplearnError: the table holds NaN or inf (nothing is written).
        OSError: the file cannot be written.
    """
    p = Path(path)
    if not np.all(np.isfinite(table)):
        raise ReplearnError(
            f"--export-feedforward {path}: the table holds NaN or inf; nothing is written "
            "(a robot cannot play it)."
        )
    p.parent.mkdir(parents=True, exist_ok=True)
    header = ",".join(["t", *joints])
    text = io.StringIO()
    np.savetxt(text, table, delimiter=",", fmt="%.17g")
    times = (np.format_float_positional(x, unique=True, trim="-") for x in t[: table.shape[0]])
    rows = [f"{a},{b}" for a, b in zip(times, text.getvalue().splitlines(), strict=True)]
    write_atomically(p, "\n".join([header, *rows]) + "\n")
    return p
