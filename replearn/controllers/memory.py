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
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from replearn.controllers.base import Controller
from replearn.errors import ReplearnError
from replearn.model.robot import Robot
from replearn.motion.reference import Reference
from replearn.motion.trajectory import Trajectory
from replearn.plants.base import Measurement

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


def save_memory(
    path: str | Path,
    law: Controller,
    robot: Robot,
    trajectory: Trajectory,
    config_json: str = "{}",
    trials: int = 0,
) -> Path:
    """Write the law's memory, what it matches, and the config that made it (atomically).

    Raises:
        ReplearnError: not an NPZ name, or the memory holds NaN or inf (nothing is written).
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
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".npz")
    os.close(fd)
    try:
        np.savez(tmp, **arrays)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def read_memory(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any], str]:
    """(state, what it matches, config JSON) of a memory file.

    Raises:
        ReplearnError: no such file, not a memory file, or a newer layout.
    """
    p = Path(path)
    if not p.is_file():
        raise ReplearnError(f"--memory: no file '{p}'; give a file written by --save-memory.")
    try:
        with np.load(p, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise ReplearnError(f"--memory: '{p}' is not an NPZ memory file ({exc}).") from None
    if "version" not in data or "meta" not in data:
        raise ReplearnError(f"--memory: '{p}' is an NPZ file but not a replearn memory.")
    version = int(data["version"])
    if version != MEMORY_VERSION:
        raise ReplearnError(
            f"--memory: '{p}' has layout version {version}; this replearn reads {MEMORY_VERSION}."
        )
    state = {k[len("memory/") :]: v for k, v in data.items() if k.startswith("memory/")}
    refuse_non_finite(state, f"--memory {p}")
    return state, json.loads(str(data["meta"])), str(data.get("config", "{}"))


def load_into(
    path: str | Path, law: Controller, robot: Robot, trajectory: Trajectory
) -> dict[str, Any]:
    """Load a memory file into a law that was just reset; returns what the file says of it.

    Raises:
        ReplearnError: the file was learnt by another law, on another robot, motion or dt.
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
        same = (
            have is not None and abs(float(have) - float(want[key])) <= 1e-12 * float(want[key])
            if key == "dt"
            else have == want[key]
        )
        if not same:
            raise ReplearnError(
                f"--memory {path}: learnt for {label} {have!r}, but this run has "
                f"{want[key]!r}; give the same {label.split(' (')[0]} or start afresh."
            )
    law.load_memory(state)
    return meta


def feedforward_table(law: Controller, reference: Reference | Trajectory, index: int) -> np.ndarray:
    """The feedforward part of trial ``index``'s command at each sample, (N, dof).

    Read from the law itself, asked for its command on the desired motion (a robot that
    follows it exactly): for a law with a learnt table (pd-feedforward's H, the ILC laws'
    u, two-mode's S_hat) that is the table. The law is then made ready for the trial again.
    """
    if isinstance(reference, Trajectory):
        reference = Reference(reference)
    tr, force = reference.trajectory, reference.force
    law.start_trial(index)
    out = np.empty((tr.steps, tr.dof))
    for i in range(tr.steps):
        y = Measurement(tr.q[i].copy(), tr.v[i].copy())
        if force is not None:
            y = y._replace(force=force[i].copy())
        out[i] = law.command(i, y)[1]
    law.start_trial(index)
    return out


def write_table(path: str | Path, t: np.ndarray, table: np.ndarray, joints: list[str]) -> Path:
    """A CSV: ``t`` plus one column per joint name, full precision (%.17g), written whole.

    Raises:
        ReplearnError: the table holds NaN or inf (nothing is written).
    """
    refuse_non_finite(table, f"feedforward {path}")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    header = ",".join(["t", *joints])
    out = io.StringIO()
    np.savetxt(out, np.column_stack([t[: table.shape[0]], table]), delimiter=",", header=header,
               comments="", fmt="%.17g")  # fmt: skip
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(out.getvalue())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p
