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

import csv
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from replearn.errors import ReplearnError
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


def read_motion(
    path: str | Path, robot: Robot, dt: float, *, smoothing: float = 0.0
) -> tuple[Trajectory, MotionNotes]:
    """The motion in ``path`` for ``robot`` on the grid t = k dt, and how it was made.

    Raises:
        ReplearnError: no such file, an unknown suffix, a missing or unknown joint column,
            a non-number, too few samples, or a time column that does not increase.
    """
    p = Path(path)
    if not p.is_file():
        raise ReplearnError(f"--motion: no file '{p}'; give a CSV, NPZ or TOML motion.")
    suffix = p.suffix.lower()
    name = p.stem
    if suffix == ".npz":
        with np.load(p, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        if "q" not in data:
            raise ReplearnError(f"--motion {p}: an NPZ motion needs 'q' (and 't' for samples).")
        names = [str(x) for x in data["joints"]] if "joints" in data else list(robot.joint_names)
        q = _by_joint(np.atleast_2d(np.asarray(data["q"], float)), names, robot, p)
        if "t" not in data:
            return _waypoints(robot, q, dt, name, VELOCITY_SCALE)
        t = np.asarray(data["t"], float)
        v = _by_joint(np.asarray(data["v"], float), names, robot, p) if "v" in data else None
        a = _by_joint(np.asarray(data["a"], float), names, robot, p) if "a" in data else None
        return _samples(t, q, v, a, dt, name, smoothing, p)
    if suffix == ".toml":
        try:
            doc = tomllib.loads(p.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ReplearnError(f"--motion {p}: not valid TOML ({exc}).") from None
        if "waypoints" not in doc:
            raise ReplearnError(
                f"--motion {p}: a TOML motion holds waypoints = [[...], ...] (and joints)."
            )
        names = [str(x) for x in doc.get("joints", robot.joint_names)]
        q = _by_joint(np.asarray(doc["waypoints"], float), names, robot, p)
        scale = float(doc.get("velocity_scale", VELOCITY_SCALE))
        return _waypoints(robot, q, dt, name, scale)
    if suffix == ".csv":
        header, rows = _read_csv(p)
        if "t" in header:
            ti = header.index("t")
            names = [h for k, h in enumerate(header) if k != ti]
            q = _by_joint(np.delete(rows, ti, axis=1), names, robot, p)
            return _samples(rows[:, ti], q, None, None, dt, name, smoothing, p)
        return _waypoints(robot, _by_joint(rows, header, robot, p), dt, name, VELOCITY_SCALE)
    raise ReplearnError(f"--motion {p}: a motion file is .csv, .npz or .toml; got '{suffix}'.")


def _read_csv(p: Path) -> tuple[list[str], np.ndarray]:
    with p.open(newline="") as f:
        reader = csv.reader(row for row in f if row.strip() and not row.startswith("#"))
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ReplearnError(f"--motion {p}: the file is empty.") from None
        rows = []
        for line, row in enumerate(reader, start=2):
            try:
                rows.append([float(x) for x in row])
            except ValueError:
                raise ReplearnError(f"--motion {p} line {line}: not all numbers: {row}.") from None
            if len(row) != len(header):
                raise ReplearnError(
                    f"--motion {p} line {line}: {len(row)} values for {len(header)} columns."
                )
    if not rows:
        raise ReplearnError(f"--motion {p}: a header and no rows.")
    return header, np.array(rows)


def _by_joint(values: np.ndarray, names: list[str], robot: Robot, p: Path) -> np.ndarray:
    """Columns named ``names`` put in the robot's joint order (every joint needed)."""
    if values.ndim != 2 or values.shape[1] != len(names):
        raise ReplearnError(
            f"--motion {p}: {values.shape} values for the {len(names)} joints {names}."
        )
    unknown = [n for n in names if n not in robot.joint_names]
    missing = [n for n in robot.joint_names if n not in names]
    if unknown or missing:
        raise ReplearnError(
            f"--motion {p}: columns must be the joints of {robot.name} "
            f"({', '.join(robot.joint_names)})"
            + (f"; unknown: {', '.join(unknown)}" if unknown else "")
            + (f"; missing: {', '.join(missing)}" if missing else "")
            + "."
        )
    return values[:, [names.index(n) for n in robot.joint_names]]


def _waypoints(
    robot: Robot, q: np.ndarray, dt: float, name: str, scale: float
) -> tuple[Trajectory, MotionNotes]:
    traj = time_waypoints(robot, q, dt, velocity_scale=scale, name=name)
    return traj, MotionNotes("waypoints", "timed by ruckig")


def _samples(
    t: np.ndarray,
    q: np.ndarray,
    v: np.ndarray | None,
    a: np.ndarray | None,
    dt: float,
    name: str,
    smoothing: float,
    p: Path,
) -> tuple[Trajectory, MotionNotes]:
    from scipy.interpolate import BPoly, UnivariateSpline

    if t.ndim != 1 or t.size != q.shape[0] or t.size < 6:
        raise ReplearnError(
            f"--motion {p}: need one time per sample and at least 6 samples; got "
            f"{t.size} times for {q.shape[0]} rows."
        )
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise ReplearnError(f"--motion {p}: t must increase; row {i + 2} has t = {t[i + 1]:g}.")
    t = t - t[0]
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
