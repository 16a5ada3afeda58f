"""Desired motions q_d(t), q_d'(t), q_d''(t) sampled on a fixed time grid."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from replearn.errors import ReplearnError
from replearn.model.robot import Robot


@dataclass(frozen=True)
class Trajectory:
    """A desired motion on the grid t_i = i dt, i = 0..steps.

    Attributes:
        t: sample times, s, shape (steps + 1,).
        q: desired positions (rad or m), shape (steps + 1, dof).
        v: desired velocities, shape (steps + 1, dof).
        a: desired accelerations, shape (steps + 1, dof).
        name: how to call it in tables and files.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    name: str = "trajectory"

    def __post_init__(self) -> None:
        who = f"trajectory '{self.name}'"
        # Plain lists (or integer arrays) are fine once they are float arrays.
        for label in ("t", "q", "v", "a"):
            value = getattr(self, label)
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError) as exc:
                raise ReplearnError(
                    f"{who}: {label} is not an array of numbers ({exc}); give it as a numpy "
                    "array or a list of equal-length rows of numbers."
                ) from exc
            if arr is not value:
                object.__setattr__(self, label, arr)
        shape = self.q.shape
        if self.q.ndim != 2 or self.v.shape != shape or self.a.shape != shape:
            raise ReplearnError(
                f"{who}: q, v, a must all be (steps + 1, dof); got "
                f"{self.q.shape}, {self.v.shape}, {self.a.shape}. Give one row per sample "
                "and one column per joint (q[:, None] for one joint)."
            )
        if self.t.shape != (shape[0],) or shape[0] < 2:
            raise ReplearnError(
                f"{who}: t must have one entry per sample (>= 2); got "
                f"{self.t.shape} for {shape[0]} samples. Sample at least two times, one row "
                "of q, v, a per time."
            )
        for label, arr in (("t", self.t), ("q", self.q), ("v", self.v), ("a", self.a)):
            if not np.all(np.isfinite(arr)):
                first = np.argwhere(~np.isfinite(arr))[0]
                raise ReplearnError(
                    f"{who}: {label} has NaN or inf values (first at index "
                    f"{tuple(int(i) for i in first)}). Give finite numbers everywhere."
                )
        steps = np.diff(self.t)
        if np.any(steps <= 0):
            i = int(np.argmax(steps <= 0))
            raise ReplearnError(
                f"{who}: t must increase, but t[{i + 1}] = {self.t[i + 1]:g} s comes after "
                f"t[{i}] = {self.t[i]:g} s. Sample on an increasing grid (time_grid)."
            )
        dt = steps[0]
        if np.any(np.abs(steps - dt) > 1e-6 * dt):
            i = int(np.argmax(np.abs(steps - dt) > 1e-6 * dt))
            raise ReplearnError(
                f"{who}: t must be uniform (every step dt = {dt:g} s), but step {i} is "
                f"{steps[i]:g} s. Resample on time_grid(duration, dt)."
            )
        if abs(self.t[0]) > 1e-9 * dt:
            raise ReplearnError(
                f"{who}: t must start at 0 s (trials are timed from 0), but t[0] = "
                f"{self.t[0]:g} s. Subtract it: t - t[0]."
            )

    @property
    def dt(self) -> float:
        """Sample time, s."""
        return float(self.t[1] - self.t[0])

    @property
    def steps(self) -> int:
        """Number of control steps (samples minus one)."""
        return self.t.size - 1

    @property
    def dof(self) -> int:
        """Number of joints it moves."""
        return self.q.shape[1]

    @property
    def duration(self) -> float:
        """Length in time, s."""
        return float(self.t[-1])

    def delayed(self, k: int) -> Trajectory:
        """This motion k samples late on the same grid: sample i is sample max(i - k, 0).

        The start (position, velocity and acceleration) is held for the first k samples; k = 0
        is this motion itself. Named '<name>, k samples late' (a memory learnt on it is told
        apart from one learnt on the motion itself).

        Raises:
            ReplearnError: k of the motion's steps or more (every sample would be the start).
        """
        if k == 0:
            return self
        if k >= self.steps:
            raise ReplearnError(
                f"known_delay {k} samples is not shorter than the trial ({self.steps} steps of "
                f"{self.dt:g} s): the law would be given the start alone; give the robot's "
                "measure delay (a few samples) or a longer trial."
            )
        late = late_samples(self.t.size, k)
        word = "sample" if k == 1 else "samples"
        return Trajectory(
            self.t, self.q[late], self.v[late], self.a[late], name=f"{self.name}, {k} {word} late"
        )

    def check_fits(self, robot: Robot) -> None:
        """Raise a ReplearnError if this motion has the wrong size for ``robot``."""
        if self.dof != robot.dof:
            raise ReplearnError(
                f"trajectory '{self.name}' moves {self.dof} joints but {robot.name} has "
                f"{robot.dof}; pick a trajectory for {robot.dof} joints (the default motion "
                "fits any robot)."
            )


def late_samples(samples: int, k: int) -> np.ndarray:
    """The index of each of ``samples`` samples k samples late: max(i - k, 0), (samples,)."""
    return np.maximum(np.arange(samples) - k, 0)


def time_grid(duration: float, dt: float) -> np.ndarray:
    """Sample times 0, dt, ..., duration (duration rounded to a whole number of steps)."""
    if not 0 < dt < np.inf:
        raise ReplearnError(f"dt must be > 0 s and finite; got {dt}. The default is 0.001 s.")
    if not 0 < duration < np.inf:
        raise ReplearnError(f"duration must be > 0 s and finite; got {duration}.")
    steps = int(round(duration / dt))
    if steps < 2:
        raise ReplearnError(f"duration {duration} s at dt {dt} s is fewer than two steps.")
    return np.arange(steps + 1) * dt


def from_functions(
    q: Callable[[np.ndarray], np.ndarray],
    v: Callable[[np.ndarray], np.ndarray],
    a: Callable[[np.ndarray], np.ndarray],
    duration: float,
    dt: float = 1e-3,
    name: str = "custom",
) -> Trajectory:
    """A motion from functions of time that return (len(t), dof) arrays."""
    t = time_grid(duration, dt)
    return Trajectory(
        t, np.asarray(q(t), float), np.asarray(v(t), float), np.asarray(a(t), float), name
    )


def from_positions(t: np.ndarray, q: np.ndarray, name: str = "sampled") -> Trajectory:
    """A motion from positions sampled on ``t``, (len(t), dof).

    Velocities and accelerations are second-order central differences of the positions.
    """
    dt = float(t[1] - t[0])
    v = np.gradient(q, dt, axis=0, edge_order=2)
    a = np.gradient(v, dt, axis=0, edge_order=2)
    return Trajectory(t, q, v, a, name)


def rest_to_rest(t: np.ndarray, duration: float) -> np.ndarray:
    """The phase s = 10 tau^3 - 15 tau^4 + 6 tau^5, tau = t / T: 0 to 1, at rest at both ends."""
    tau = np.clip(t / duration, 0.0, 1.0)
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def polynomial(
    coefficients: Sequence[Sequence[float]], duration: float, dt: float = 1e-3, name: str = "poly"
) -> Trajectory:
    """Per-joint polynomials: joint j follows sum_k coefficients[j][k] t^k."""
    polys = [np.polynomial.Polynomial(c) for c in coefficients]
    return from_functions(
        lambda t: np.stack([p(t) for p in polys], axis=1),
        lambda t: np.stack([p.deriv(1)(t) for p in polys], axis=1),
        lambda t: np.stack([p.deriv(2)(t) for p in polys], axis=1),
        duration,
        dt,
        name,
    )


def sinusoid(
    offset: Sequence[float],
    amplitude: Sequence[float],
    frequency: Sequence[float],
    phase: Sequence[float] | None = None,
    duration: float = 2.0,
    dt: float = 1e-3,
    name: str = "sinusoid",
) -> Trajectory:
    """Per-joint q_j = offset_j + amplitude_j sin(2 pi frequency_j t + phase_j); frequency in Hz."""
    c, A, f = (np.asarray(x, float) for x in (offset, amplitude, frequency))
    p = np.zeros_like(c) if phase is None else np.asarray(phase, float)
    w = 2 * np.pi * f
    return from_functions(
        lambda t: c + A * np.sin(np.outer(t, w) + p),
        lambda t: A * w * np.cos(np.outer(t, w) + p),
        lambda t: -A * w**2 * np.sin(np.outer(t, w) + p),
        duration,
        dt,
        name,
    )


def _ch4(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    w = np.pi
    q = np.stack([np.sin(w * t), np.cos(w * t)], 1)
    v = np.stack([w * np.cos(w * t), -w * np.sin(w * t)], 1)
    return q, v, -(w**2) * q


def _ch8(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = np.stack([0.5 * t**2 + 2 * np.sin(2.5 * t), t + np.sin(5 * t)], 1)
    v = np.stack([t + 5 * np.cos(2.5 * t), 1 + 5 * np.cos(5 * t)], 1)
    a = np.stack([1 - 12.5 * np.sin(2.5 * t), -25 * np.sin(5 * t)], 1)
    return q, v, a


#: name -> (joints, default duration in s, where it comes from)
THESIS_TRAJECTORIES = {
    "ch4": (2, 2.0, "(4.4) q1 = sin(pi t), q2 = cos(pi t); one period, 2 s (our choice)"),
    "ch6": (1, 2.5, "(6.4) q = 1.25 t^3 - 0.9375 t^4 + 0.1875 t^5 over 2.5 s"),
    "ch8": (2, 2.0, "(8.11) q1 = 0.5 t^2 + 2 sin(2.5 t), q2 = t + sin(5 t); 2 s (our choice)"),
    "ch10": (2, 2.0, "(10.4) q1 = 3t^2 - 2t^3 + 0.375t^4, q2 = 4.5t^2 - 3t^3 + 0.5625t^4, 2 s"),
}


def thesis_trajectory(name: str, duration: float | None = None, dt: float = 1e-3) -> Trajectory:
    """A desired motion of the thesis by chapter: 'ch4', 'ch6', 'ch8' or 'ch10'."""
    if name not in THESIS_TRAJECTORIES:
        raise ReplearnError(
            f"unknown thesis trajectory '{name}'; known: {', '.join(THESIS_TRAJECTORIES)}."
        )
    _, default_duration, _ = THESIS_TRAJECTORIES[name]
    T = default_duration if duration is None else duration
    if name == "ch6":
        return polynomial([[0, 0, 0, 1.25, -0.9375, 0.1875]], T, dt, "ch6")
    if name == "ch10":
        return polynomial([[0, 0, 3, -2, 0.375], [0, 0, 4.5, -3, 0.5625]], T, dt, "ch10")
    fn = _ch4 if name == "ch4" else _ch8
    t = time_grid(T, dt)
    return Trajectory(t, *fn(t), name=name)


def default_motion(
    robot: Robot, duration: float = 2.0, dt: float = 1e-3, amplitude: float = 0.5
) -> Trajectory:
    """A motion for any robot: every joint out and back, at rest at both ends.

    Joint j follows q_j = q0_j + A_j sin^2(pi t / T) from the robot's reference posture q0,
    towards the middle of its range. A_j is ``amplitude`` (rad, or a tenth of it in m for a
    prismatic joint), reduced so that the motion stays in the inner 60 % of the position
    range and its peak speed, A_j pi / T, below half the URDF's velocity limit.
    """
    lim = robot.limits
    q0 = robot.reference.copy()
    prismatic = np.array(robot.prismatic)
    A = np.where(prismatic, 0.1 * amplitude, amplitude)
    bounded = np.isfinite(lim.lower) & np.isfinite(lim.upper)
    span = np.where(bounded, lim.upper - lim.lower, np.inf)
    middle = np.where(bounded, 0.5 * (np.nan_to_num(lim.lower) + np.nan_to_num(lim.upper)), 0.0)
    direction = np.where(q0 > middle, -1.0, 1.0)
    # Room from q0 to the edge of the inner 60 % of the range, in the direction of motion.
    inner_hi = middle + 0.3 * np.where(bounded, span, 0.0)
    inner_lo = middle - 0.3 * np.where(bounded, span, 0.0)
    # q0 lies inside the limits and the motion heads for the middle, so room >= 0.3 span.
    room = np.where(bounded, np.where(direction > 0, inner_hi - q0, q0 - inner_lo), np.inf)
    A = np.minimum(A, room)
    A = np.minimum(A, 0.5 * lim.velocity * duration / np.pi)
    A = direction * A
    w = np.pi / duration
    return from_functions(
        lambda t: q0 + np.outer(np.sin(w * t) ** 2, A),
        lambda t: np.outer(w * np.sin(2 * w * t), A),
        lambda t: np.outer(2 * w**2 * np.cos(2 * w * t), A),
        duration,
        dt,
        "default",
    )


def named_trajectory(name: str, robot: Robot, duration: float | None, dt: float) -> Trajectory:
    """What ``--trajectory NAME`` means: 'default' or a thesis trajectory, fitted to ``robot``."""
    if name == "default":
        traj = default_motion(robot, 2.0 if duration is None else duration, dt)
    else:
        traj = thesis_trajectory(name, duration, dt)
    traj.check_fits(robot)
    return traj
