"""A motion from a file: sampled positions (CSV or NPZ) or waypoints (CSV or TOML without t).

- CSV with a ``t`` column and one column per joint, by joint name: sampled positions.
- NPZ with ``t`` and ``q`` (rows of samples; ``joints``, their names, optional: else the
  robot's order), and optionally ``v`` and ``a``: velocities and accelerations as given.
- CSV without ``t`` (one column per joint) or TOML (``joints = [...]`` and
  ``waypoints = [[...], ...]``, optional ``velocity_scale``): postures the arm stops at,
  timed by :func:`replearn.motion.timing.time_waypoints`.

Sampled positions without velocities are fitted per joint by a quintic smoothing spline
(scipy's ``UnivariateSpline``, k = 5; ``smoothing`` is the RMS error the fit may leave, 0 to
interpolate), whose derivatives give v and a. Its error is said in :class:`MotionNotes`: the
fit's RMS residual on the samples and an estimate of the velocity and acceleration error
(the difference from a spline through every other sample, which has about 2^4 = 16 times
the error of the full one for smooth motions). Given v and a (NPZ) on another grid are
resampled by quintic Hermite interpolation (exact at the samples); on the trial's own grid
(t_k = k dt) they are taken as they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from replearn.errors import ReplearnError
from replearn.fileio import as_path, did_you_mean, parse_toml, read_csv, read_npz, read_text
from replearn.model.robot import Robot
from replearn.motion.timing import VELOCITY_SCALE, time_waypoints
from replearn.motion.trajectory import Trajectory, time_grid


@dataclass(frozen=True)
class MotionNotes:
    """How a motion file was read, and the error of what was derived.

    Attributes:
        kind: 'samples', 'samples with derivatives' or 'waypoints'.
        method: how v and a were found ('given', 'quintic spline', 'quintic Hermite',
            'ruckig').
        fit_rms: RMS of the spline's residual on the position samples (rad), or 0.
        velocity_error: estimated RMS error of v (rad/s), or 0 where given or timed.
        acceleration_error: estimated RMS error of a (rad/s^2), or 0 where given or timed.
    """

    kind: str
    method: str
    fit_rms: float = 0.0
    velocity_error: float = 0.0
    acceleration_error: float = 0.0

    def line(self) -> str:
        """One line for the run's header and its JSON."""
        if self.method != "quintic spline":
            return f"{self.kind}, v and a {self.method}"
        return (
            f"{self.kind}, v and a by a quintic spline (fit RMS {self.fit_rms:.2e}, "
            f"estimated RMS error of v {self.velocity_error:.2e}, of a "
            f"{self.acceleration_error:.2e})"
        )


#: the arrays an NPZ motion may hold.
NPZ_KEYS = ("t", "q", "v", "a", "joints")
#: the keys a TOML waypoints file may hold.
TOML_KEYS = ("joints", "waypoints", "velocity_scale")
#: most samples of a motion on the trial's grid unless the caller says (``max_samples``).
MAX_SAMPLES = 200_000


def read_motion(
    path: str | Path,
    robot: Robot,
    dt: float,
    *,
    smoothing: float = 0.0,
    max_samples: int = MAX_SAMPLES,
) -> tuple[Trajectory, MotionNotes]:
    """The motion in ``path`` for ``robot`` on the grid t = k dt, and how it was made.

    The file is read within the data cap of :mod:`replearn.fileio` (512 MB,
    ``REPLEARN_MAX_DATA_MB``); text as UTF-8 with or without a byte-order mark.

    Raises:
        ReplearnError: no such file, too large, an unknown suffix, not UTF-8, a missing,
            unknown or repeated joint column or key, a value that is not a finite real
            number (its line or sample), too few samples, a time column that does not
            increase, or more than ``max_samples`` samples on the grid.
    """
    p = as_path(path, "--motion")
    where = f"--motion {p}"
    suffix = p.suffix.lower()
    name = p.stem
    if suffix not in (".csv", ".npz", ".toml"):
        raise ReplearnError(f"{where}: a motion file is .csv, .npz or .toml; got '{suffix}'.")
    missing = "give a CSV, NPZ or TOML motion"
    if suffix == ".npz":
        data = read_npz(p, "--motion", missing)
        for key in data:
            if key not in NPZ_KEYS:
                hint = did_you_mean(key, NPZ_KEYS)
                raise ReplearnError(
                    f"{where}: the array '{key}' is not part of a motion.{hint} An NPZ motion "
                    f"holds {', '.join(NPZ_KEYS)}."
                )
        if "q" not in data:
            raise ReplearnError(f"{where}: an NPZ motion needs 'q' (and 't' for samples).")
        names = _names(data["joints"], where, "joints") if "joints" in data else None
        names = names or list(robot.joint_names)
        raw = np.atleast_2d(_real(data["q"], where, "q"))
        q = _by_joint(raw, names, robot, where)
        if "t" not in data:
            return _waypoints(robot, q, dt, name, VELOCITY_SCALE, max_samples, where)
        if ("v" in data) != ("a" in data):
            have, lack = ("v", "a") if "v" in data else ("a", "v")
            raise ReplearnError(
                f"{where}: it has '{have}' but no '{lack}'; give both (velocities and "
                "accelerations, used as given) or neither (fitted by a quintic spline)."
            )
        t = _real(data["t"], where, "t")
        v = a = None
        if "v" in data:
            v, a = (_real(data[k], where, k) for k in ("v", "a"))
            for key, arr in (("v", v), ("a", a)):
                if arr.shape != raw.shape:
                    raise ReplearnError(
                        f"{where}: '{key}' has shape {arr.shape} but 'q' has {raw.shape}; "
                        "give one row per sample and a column per joint in each."
                    )
            v, a = (_by_joint(x, names, robot, where) for x in (v, a))
        return _samples(t, q, v, a, dt, name, smoothing, where, max_samples)
    if suffix == ".toml":
        doc = parse_toml(read_text(p, "--motion", "data", missing), where)
        for key in doc:
            if key not in TOML_KEYS:
                raise ReplearnError(
                    f"{where}: unknown key '{key}'.{did_you_mean(key, TOML_KEYS)} A TOML motion "
                    f"holds {', '.join(TOML_KEYS)}."
                )
        if "waypoints" not in doc:
            raise ReplearnError(
                f"{where}: a TOML motion holds waypoints = [[...], ...] (and joints)."
            )
        names = _names(doc["joints"], where, "joints") if "joints" in doc else None
        names = names or list(robot.joint_names)
        q = _by_joint(_rows(doc["waypoints"], where, "waypoints"), names, robot, where)
        scale = doc.get("velocity_scale", VELOCITY_SCALE)
        if isinstance(scale, bool) or not isinstance(scale, int | float) or not 0 < scale <= 1:
            raise ReplearnError(
                f"{where}: velocity_scale is the fraction of the URDF's velocity limit in "
                f"(0, 1] (default {VELOCITY_SCALE}); got {scale!r:.40}."
            )
        return _waypoints(robot, q, dt, name, float(scale), max_samples, where)
    header, rows, _ = read_csv(p, "--motion", "joint position")
    if "t" in header:
        ti = header.index("t")
        names = [h for k, h in enumerate(header) if k != ti]
        q = _by_joint(np.delete(rows, ti, axis=1), names, robot, where)
        return _samples(rows[:, ti], q, None, None, dt, name, smoothing, where, max_samples)
    q = _by_joint(rows, header, robot, where)
    return _waypoints(robot, q, dt, name, VELOCITY_SCALE, max_samples, where)


def _real(value: np.ndarray, where: str, key: str) -> np.ndarray:
    """An NPZ array of finite real numbers as floats (its first bad entry said)."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        kind = {"c": "complex numbers", "b": "true/false", "U": "text", "S": "bytes"}.get(
            arr.dtype.kind, f"of type {arr.dtype}"
        )
        raise ReplearnError(
            f"{where}: '{key}' holds {kind}; a motion is real numbers (rad, rad/s, rad/s^2, s)."
        )
    arr = arr.astype(float)
    bad = ~np.isfinite(arr)
    if bad.any():
        at = tuple(int(i) for i in np.argwhere(bad)[0])
        place = f"sample {at[0]}" + (f", column {at[1]}" if len(at) > 1 else "")
        raise ReplearnError(
            f"{where}: '{key}' has {arr[at]} at {place} (counted from 0); every value is a "
            "finite number."
        )
    return arr


def _names(value: Any, where: str, key: str) -> list[str]:
    """Joint names: a list of distinct, non-empty texts."""
    items = value.tolist() if isinstance(value, np.ndarray) else value
    if not isinstance(items, list) or not all(isinstance(n, str) and n.strip() for n in items):
        raise ReplearnError(f"{where}: '{key}' is a list of joint names (text); got {value!r:.60}.")
    if not items:
        raise ReplearnError(f"{where}: '{key}' names no joint; name every joint or leave it out.")
    names = [n.strip() for n in items]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise ReplearnError(f"{where}: the joint '{n}' is named twice in '{key}'; keep one.")
    return names


def _rows(value: Any, where: str, key: str) -> np.ndarray:
    """A TOML list of rows of finite numbers (waypoints) as an array; the first bad one said."""
    if not isinstance(value, list) or not value:
        raise ReplearnError(
            f"{where}: '{key}' is a list of rows, one number per joint: [[0.0, 0.1], ...]."
        )
    width = None
    for i, row in enumerate(value, start=1):
        if not isinstance(row, list):
            raise ReplearnError(f"{where}: {key} row {i} is {row!r:.40}, not a list of numbers.")
        if width is None:
            width = len(row)
        if len(row) != width:
            raise ReplearnError(
                f"{where}: {key} row {i} has {len(row)} value(s), row 1 has {width}; give one "
                "per joint in every row."
            )
        for j, x in enumerate(row, start=1):
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
                raise ReplearnError(
                    f"{where}: {key} row {i}, value {j} is {x!r:.40}; every value is a finite "
                    "number (rad)."
                )
    return np.array(value, dtype=float)


def _by_joint(values: np.ndarray, names: list[str], robot: Robot, where: str) -> np.ndarray:
    """Columns named ``names`` put in the robot's joint order (every joint needed)."""
    if values.ndim != 2 or values.shape[1] != len(names):
        raise ReplearnError(f"{where}: {values.shape} values for the {len(names)} joints {names}.")
    unknown = [n for n in names if n not in robot.joint_names]
    missing = [n for n in robot.joint_names if n not in names]
    if unknown or missing:
        raise ReplearnError(
            f"{where}: columns must be the joints of {robot.name} "
            f"({', '.join(robot.joint_names)})"
            + (f"; unknown: {', '.join(unknown)}" if unknown else "")
            + (f"; missing: {', '.join(missing)}" if missing else "")
            + "."
        )
    return values[:, [names.index(n) for n in robot.joint_names]]


def _waypoints(
    robot: Robot,
    q: np.ndarray,
    dt: float,
    name: str,
    scale: float,
    max_samples: int,
    where: str,
) -> tuple[Trajectory, MotionNotes]:
    try:
        traj = time_waypoints(
            robot, q, dt, velocity_scale=scale, name=name, max_samples=max_samples
        )
    except ReplearnError as exc:  # said of the file: "--motion way.toml: ..."
        prefix = f"waypoints '{name}': "
        text = str(exc)
        if not text.startswith(prefix):
            raise
        raise ReplearnError(f"{where}: {text[len(prefix) :]}") from None
    return traj, MotionNotes("waypoints", "timed by ruckig")


def _samples(
    t: np.ndarray,
    q: np.ndarray,
    v: np.ndarray | None,
    a: np.ndarray | None,
    dt: float,
    name: str,
    smoothing: float,
    where: str,
    max_samples: int,
) -> tuple[Trajectory, MotionNotes]:
    from scipy.interpolate import BPoly, UnivariateSpline

    # a quintic spline needs 6 samples, and its error estimate fits every other one (12)
    need = 6 if v is not None else 12
    if t.ndim != 1 or t.size != q.shape[0] or t.size < need:
        raise ReplearnError(
            f"{where}: need one time per sample and at least {need} samples; got "
            f"{t.size} times for {q.shape[0]} rows."
        )
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise ReplearnError(
            f"{where}: t must increase; sample {i + 2} has t = {t[i + 1]:g} after {t[i]:g}."
        )
    t = t - t[0]
    if not np.isfinite(t[-1]) or not np.all(np.diff(t) > 0) or t[-1] / dt > max_samples:
        if not np.all(np.diff(t) > 0):
            raise ReplearnError(f"{where}: t's steps are too small to tell the samples apart.")
        raise ReplearnError(
            f"{where}: the motion lasts {t[-1]:g} s, {t[-1] / dt:.3g} samples at dt {dt:g} s, "
            f"above the cap of {max_samples}; use a larger dt or raise the cap (--max-samples)."
        )
    grid = time_grid(float(t[-1]), dt)
    grid = grid[grid <= t[-1] + 1e-9 * dt]
    same_grid = grid.size == t.size and np.allclose(grid, t, rtol=0, atol=1e-9 * dt)
    if v is not None and a is not None:
        if same_grid:
            return Trajectory(grid, q, v, a, name), MotionNotes("samples with derivatives", "given")
        cols = []
        for j in range(q.shape[1]):
            poly = BPoly.from_derivatives(t, np.stack([q[:, j], v[:, j], a[:, j]], axis=1))
            cols.append([poly(grid, nu) for nu in range(3)])
        out = np.array(cols)  # (dof, 3, samples)
        traj = Trajectory(grid, out[:, 0].T, out[:, 1].T, out[:, 2].T, name)
        return traj, MotionNotes("samples with derivatives", "quintic Hermite")
    s = q.shape[0] * smoothing**2
    fit, half_fit = np.empty((3, grid.size, q.shape[1])), np.empty((3, grid.size, q.shape[1]))
    residual = []
    for j in range(q.shape[1]):
        full = UnivariateSpline(t, q[:, j], k=5, s=s)
        half = UnivariateSpline(t[::2], q[::2, j], k=5, s=s / 2)
        residual.append(full(t) - q[:, j])
        for nu in range(3):
            fit[nu, :, j] = full(grid, nu)
            half_fit[nu, :, j] = half(grid, nu)
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    # the half-data spline's error is ~16x the full one's: (half - full) ~ 15 x error(full)
    notes = MotionNotes(
        "samples",
        "quintic spline",
        fit_rms=rms(residual),
        velocity_error=rms(half_fit[1] - fit[1]) / 15,
        acceleration_error=rms(half_fit[2] - fit[2]) / 15,
    )
    return Trajectory(grid, fit[0], fit[1], fit[2], name), notes


def resample(trajectory: Trajectory, dt: float) -> Trajectory:
    """The same motion on t = k dt (quintic Hermite through q, v, a at its samples)."""
    from scipy.interpolate import BPoly

    t = trajectory.t
    grid = time_grid(trajectory.duration, dt)
    grid = grid[grid <= t[-1] + 1e-9 * dt]
    out = np.empty((3, grid.size, trajectory.dof))
    for j in range(trajectory.dof):
        stacked = np.stack([trajectory.q[:, j], trajectory.v[:, j], trajectory.a[:, j]], axis=1)
        poly = BPoly.from_derivatives(t, stacked)
        for nu in range(3):
            out[nu, :, j] = poly(grid, nu)
    return Trajectory(grid, out[0], out[1], out[2], trajectory.name)
