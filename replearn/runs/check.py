"""Will these gains converge on this robot? A check before any trial, from the trial model.

Readings, our choices and what was measured: ``docs/readings.md``
(replearn.runs.check).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from replearn.analysis.frozen import (
    FREQUENCIES,
    POSTURES,
    ROUNDING,
    NotCheckable,
    Operator,
    samples,
)
from replearn.analysis.trial_model import power_norm
from replearn.controllers.base import Controller
from replearn.core.task import PlantSpec, Task
from replearn.errors import ReplearnError
from replearn.model.robot import Robot
from replearn.motion.trajectory import Trajectory
from replearn.options import Options, integer, word
from replearn.plants.base import Plant

#: within this of 1, a contraction is reported as slow.
SLOW = 1e-3


#: samples along the motion at which the fast check takes the lifted diagonal blocks.
DIAGONALS = 41

#: a frozen-time spectral radius (with a Q-filter) within this of 1 is "marginal": closer than
#: the estimate can tell convergence from slow growth (docs/readings.md, replearn.runs.check).
MARGINAL = 5e-3

VERDICTS = (
    "converges monotonically", "converges", "diverges", "not checkable", "may diverge",
    "marginal",
)  # fmt: skip


@dataclass(frozen=True)
class CheckResult:
    """What :func:`check` found.

    Attributes:
        law: the controller's name.
        verdict: one of :data:`VERDICTS` ('marginal': a Q-filtered law whose frozen-time
            radius is within :data:`MARGINAL` of 1, which the fast check cannot decide).
        norm: ||I - L G||_2, the per-trial contraction bound of the feedforward's distance to
            the exact one (None when not checkable).
        radius: rho(I - L G), which decides asymptotic convergence (None when not checkable).
        reason: why not checkable, or how the figures were found.
        seconds: what the check cost, s.
        details: anything else (iterations, method of rho, the model's ||G||).
    """

    law: str
    verdict: str
    norm: float | None = None
    radius: float | None = None
    reason: str = ""
    seconds: float = 0.0
    details: dict[str, Any] | None = None

    @property
    def checkable(self) -> bool:
        """Whether the law has a linear learning map that was checked."""
        return self.verdict != "not checkable"

    @property
    def converges(self) -> bool:
        """Predicted to converge (monotonically or not)."""
        return self.verdict in VERDICTS[:2]

    def report(self, supervised: bool | None = None) -> str:
        """One line a person reads: the verdict, the figures that make it, what to do.

        ``supervised``: whether the run it precedes is supervised (:mod:`replearn.runs.
        supervisor`), which changes the advice; None for a check on its own.
        """
        guard = {
            True: "the supervisor (on) goes back to the best trial's memory if a trial gets worse",
            False: "the run is not supervised: drop --supervise off to guard it",
            None: "keep the supervisor on (the default of replearn run)",
        }[supervised]
        if not self.checkable or self.norm is None or self.radius is None:
            watch = (
                "nothing watches the trials (--supervise off)"
                if supervised is False
                else "the supervisor watches every trial instead"
            )
            return f"{self.law} is not checkable: {self.reason}; {watch}."
        d = self.details or {}
        norm, radius = _figure(self.norm), _figure(self.radius)
        at = f" at {d['norm_at_hz']:.3g} Hz" if "norm_at_hz" in d else ""
        tail = " on the nominal model"
        if self.verdict == "converges monotonically" and 1.0 - self.norm < SLOW:
            return (
                f"{self.law} never grows from one trial to the next: ||I - LG|| = {norm} "
                f"(no frequency grows; those the loop barely passes are learnt slowly), "
                f"spectral radius {radius}{tail}; nothing to do."
            )
        if self.verdict == "converges monotonically":
            return (
                f"{self.law} converges: each trial's feedforward error is at most {norm} x the "
                f"last's (||I - LG||), {radius} x in the end (spectral radius){tail}; "
                "nothing to do."
            )
        if self.verdict == "converges":
            return (
                f"{self.law} converges after a transient: spectral radius {radius} < 1, but "
                f"||I - LG|| = {norm}{at} > 1, so some trials may rise before it falls{tail}; "
                f"{guard}."
            )
        if self.verdict == "marginal":
            return (
                f"{self.law} is marginal{tail}: frozen-time spectral radius {radius}, within "
                f"{MARGINAL:.1%} of 1, too close for this estimate to tell convergence from "
                f"slow growth (`replearn check --exact` decides), and ||I - LG|| = {norm}{at}: "
                f"a trial may rise before the error falls; {guard}."
            )
        if self.verdict == "may diverge" and self.radius > 1 + ROUNDING:
            return (
                f"{self.law} may diverge: ||I - LG|| = {norm}{at} and a frozen-time spectral "
                f"radius {radius}{tail} (an estimate with a Q-filter; `replearn check --exact` "
                f"computes the exact one); {guard}."
            )
        if self.verdict == "may diverge":
            return (
                f"{self.law} may diverge slowly: every eigenvalue of I - LG is 1 (radius "
                f"{radius}: the update does not see the loop's one-step delay) and "
                f"||I - LG|| = {norm}{at} > 1, a frequency that can grow over hundreds of "
                f"trials{tail}; {guard}, or filter it (--gain qfilter=auto)."
            )
        return (
            f"{self.law} diverges: spectral radius {radius} > 1, ||I - LG|| = {norm}{at}"
            f"{tail}; lower its learning gain (`replearn controllers {self.law}` names it), "
            f"or {guard}."
        )


def check(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    model: Robot,
    *,
    knowledge: PlantSpec = None,
    exact: bool = False,
    iterations: int = 60,
    postures: int = POSTURES,
    frequencies: int = FREQUENCIES,
    plant_model: Robot | None = None,
) -> CheckResult:
    """Predict, before any trial, whether ``controller``'s gains converge (docs/readings.md).

    Args:
        plant: the plant to be driven (only its type and its spec are used: the law knows
            only the model).
        controller: the law with its gains; it is reset here (as :func:`replearn.learn`
            does before the first trial).
        trajectory: the desired motion.
        model: the nominal robot the law is given.
        knowledge: what the law is told of the plant (``Task.plant``; None for
            ``plant.spec``, as :func:`replearn.learn` does).
        exact: the lifted figures (power iteration on the whole trial model, the diagonal
            blocks at every sample, Arnoldi with a Q-filter) instead of the fast ones.
        iterations: most power iterations for the norm (``exact``).
        postures: how many frozen postures along the motion (fast).
        frequencies: points of the frequency grid, 0 to Nyquist (fast).
        plant_model: the robot whose trial model stands for the plant (``Task.plant_model``:
            the law keeps the gains it resolves on ``model``); None: ``model``.
    """
    start = time.perf_counter()
    spec = plant.spec if knowledge is None else knowledge
    task = Task(trajectory, model, spec, plant_model=plant_model)
    name = getattr(controller, "name", type(controller).__name__)
    N = trajectory.steps
    try:
        if exact:
            T0, Tt0 = controller.learning_map(task)
            frozen = controller.frozen_map(task, np.arange(N), fresh=False)
        else:
            frozen = controller.frozen_map(
                task, np.union1d(samples(N, postures), samples(N, DIAGONALS))
            )
    except NotCheckable as why:
        controller.reset(task)  # as for a checkable law: its options are checked on the task
        return CheckResult(name, "not checkable", reason=str(why))
    details: dict[str, Any] = {}
    if exact:
        shape = (N, model.dof)
        D = frozen.metric

        def T(x):
            return T0(x * D) / D

        def Tt(x):
            return Tt0(x / D) * D

        norm = power_norm(T, Tt, shape, iterations)
        how = "norm by power iteration on the lifted map"
        radius, method = frozen.lifted_radius(np.arange(N), norm)
        if radius is None:
            radius, method = spectral_radius(T, shape)
    else:
        # rho from the structure (lifted_radius), else from the frozen frequency response
        structured = frozen.qfilter is None and (frozen.diagonal is not None or frozen.selfadjoint)
        norm, freq_radius, where = frozen.frequency_norm(
            samples(N, postures), frequencies, radius=not structured
        )
        details.update(where)
        how = f"norm from the frozen-time frequency response at {postures} postures"
        radius, method = frozen.lifted_radius(samples(N, DIAGONALS), norm)
        if radius is None:
            radius, method = freq_radius, "the frozen-time frequency response"
    details["radius_method"] = method
    if norm <= 1.0 + ROUNDING:
        verdict = VERDICTS[0]
    elif radius < 1.0:
        verdict = VERDICTS[1]
    elif radius <= 1.0 + ROUNDING:
        verdict = VERDICTS[4]  # marginal: every eigenvalue 1, and some frequency grows
    else:
        verdict = VERDICTS[2]
    if verdict in VERDICTS[2::2] and method == "the frozen-time frequency response":
        # a Q-filter makes T non-causal: the frozen-time rho is an estimate, not the lifted
        # map's (on the Panda with the noise's Q-filter it says 1.12 while the run falls);
        # a radius of 1 is the filter's stop band (nothing learnt there), not a decision
        verdict = VERDICTS[4] if radius > 1.0 + MARGINAL else VERDICTS[5]
    return CheckResult(
        name,
        verdict,
        norm,
        radius,
        reason=f"{how}, radius by {method}",
        seconds=time.perf_counter() - start,
        details=details,
    )


#: how bad a verdict is, for the worst over a band (not checkable: no figure to compare).
SEVERITY = {
    "converges monotonically": 0, "converges": 1, "marginal": 2, "may diverge": 3,
    "diverges": 4,
}  # fmt: skip


@dataclass(frozen=True)
class CheckOptions(Options):
    """What ``replearn check`` adds to a run's description: the band of its robust figure.

    The band: every body's mass and inertia (:meth:`Robot.with_bodies_scaled`) from LOW to
    HIGH times the nominal model's, the plant's trial model taken at the band's corners while
    the law keeps the gains it resolves on the nominal model (docs/readings.md,
    replearn.runs.check, "Robust margin and verdicts against runs").
    """

    owner: ClassVar[str] = "check"

    band: str = word(
        "0.5:2",
        help="inertia band of the robust figure: every body's mass and inertia from LOW to "
        "HIGH times the model's, LOW:HIGH with 0 < LOW <= 1 <= HIGH (1:1: the nominal only)",
    )
    corners: int = integer(
        4,
        help="random corners of the band (each body LOW or HIGH, seeded) beside its four "
        "fixed ones (all LOW, all HIGH, alternating both ways)",
        low=0,
        high=64,
    )

    def check(self) -> None:
        """The band is LOW:HIGH with 0 < LOW <= 1 <= HIGH."""
        band_limits(self.band)

    @property
    def band_limits(self) -> tuple[float, float]:
        """(LOW, HIGH) of :attr:`band`."""
        return band_limits(self.band)


def band_limits(text: str) -> tuple[float, float]:
    """(LOW, HIGH) of a band's text ``LOW:HIGH``, or a ReplearnError saying what it takes."""
    low, colon, high = text.partition(":")
    try:
        lo, hi = float(low), float(high)
    except ValueError:
        lo = hi = float("nan")
    if not colon or not (0.0 < lo <= 1.0 <= hi < float("inf")):
        raise ReplearnError(
            f"check: option band is LOW:HIGH with 0 < LOW <= 1 <= HIGH (e.g. 0.5:2); got {text!r}."
        )
    return lo, hi


def band_corners(
    bodies: int, low: float, high: float, count: int = 4, seed: int = 0
) -> list[tuple[str, tuple[float, ...]]]:
    """The band's corners to check: (label, a factor per body), without repeats.

    All ``low``, all ``high``, alternating from each end, then ``count`` random ones (each body
    ``low`` or ``high``, seeded by ``seed``). A band of 1:1 gives one corner, all 1.
    """
    alternate = tuple(low if j % 2 == 0 else high for j in range(bodies))
    fixed = [
        (f"all x {low:g}", (low,) * bodies),
        (f"all x {high:g}", (high,) * bodies),
        (f"{low:g}/{high:g} alternating", alternate),
        (f"{high:g}/{low:g} alternating", tuple(low * high / f for f in alternate)),
    ]
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, 2, size=(count, bodies)).astype(bool)
    for k, row in enumerate(pick):
        fixed.append((f"random {k + 1}", tuple(high if b else low for b in row)))
    seen: set[tuple[float, ...]] = set()
    out = []
    for label, factors in fixed:
        if factors not in seen:
            seen.add(factors)
            out.append((label, factors))
    return out


@dataclass(frozen=True)
class RobustResult:
    """The check over a band of plant models (:func:`robust_check`).

    Attributes:
        band: (LOW, HIGH), the factors of every body's mass and inertia.
        cases: (corner's label, its CheckResult), one per plant model checked.
        seconds: what the band cost, s.
    """

    band: tuple[float, float]
    cases: tuple[tuple[str, CheckResult], ...]
    seconds: float = 0.0

    @property
    def checkable(self) -> bool:
        """Whether every corner had figures."""
        return bool(self.cases) and all(r.checkable for _, r in self.cases)

    @property
    def worst(self) -> tuple[str, CheckResult]:
        """The corner with the worst verdict (then the largest radius, then norm)."""
        return max(
            self.cases,
            key=lambda c: (SEVERITY.get(c[1].verdict, -1), c[1].radius or 0.0, c[1].norm or 0.0),
        )

    @property
    def verdict(self) -> str:
        """The worst verdict over the band."""
        return self.worst[1].verdict

    @property
    def radius(self) -> float | None:
        """The largest spectral radius over the band (None: not checkable)."""
        return max((r.radius for _, r in self.cases if r.radius is not None), default=None)

    @property
    def norm(self) -> float | None:
        """The largest ||I - LG|| over the band (None: not checkable)."""
        return max((r.norm for _, r in self.cases if r.norm is not None), default=None)

    def report(self) -> str:
        """One line: the worst verdict and figures over the band, and where they are."""
        lo, hi = self.band
        head = f"robust over inertia x{lo:g} to x{hi:g} ({len(self.cases)} models)"
        if not self.checkable or self.radius is None or self.norm is None:
            return f"{head}: not checkable."
        at_r = max(self.cases, key=lambda c: c[1].radius or 0.0)[0]
        at_n = max(self.cases, key=lambda c: c[1].norm or 0.0)[0]
        label, _ = self.worst
        return (
            f"{head}: worst verdict '{self.verdict}' (at {label}), spectral radius up to "
            f"{_figure(self.radius)} (at {at_r}), ||I - LG|| up to {_figure(self.norm)} "
            f"(at {at_n})."
        )


def robust_check(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    model: Robot,
    options: CheckOptions | None = None,
    *,
    knowledge: PlantSpec = None,
    exact: bool = False,
    seed: int = 0,
) -> RobustResult:
    """:func:`check` with the plant's trial model at each corner of ``options.band``.

    The law resolves its gains (and its own model) on ``model`` as it would run; the plant's
    trial model is that of ``model`` with every body's mass and inertia scaled
    (:func:`band_corners`). The worst verdict and figures over the corners is the robust one.
    """
    start = time.perf_counter()
    o = CheckOptions() if options is None else options
    low, high = o.band_limits
    bodies = model.model.njoints - 1
    cases = []
    for label, factors in band_corners(bodies, low, high, o.corners, seed):
        scaled = model.with_bodies_scaled(factors, f"{model.name} ({label})")
        result = check(
            plant, controller, trajectory, model, knowledge=knowledge, exact=exact,
            plant_model=scaled,
        )  # fmt: skip
        cases.append((label, result))
        if not result.checkable:
            break
    return RobustResult((low, high), tuple(cases), time.perf_counter() - start)


def _figure(x: float) -> str:
    """A figure near 1 as 1 - d, where six digits would round it to 1."""
    if abs(1.0 - x) <= ROUNDING:
        return "1"
    if abs(1.0 - x) < 1e-5:
        return f"1 {'-' if x < 1 else '+'} {abs(1.0 - x):.2g}"
    return f"{x:.6g}"


def spectral_radius(
    T: Operator, shape: tuple[int, int], steps: int = 40, seed: int = 0
) -> tuple[float, str]:
    """Rho(T) as the largest |Ritz value| of a ``steps``-step Arnoldi (docs/readings.md)."""
    size = shape[0] * shape[1]
    m = min(steps, size)
    V = np.zeros((m + 1, size))
    H = np.zeros((m + 1, m))
    v = np.random.default_rng(seed).standard_normal(size)
    V[0] = v / np.linalg.norm(v)
    k = m
    for j in range(m):
        w = T(V[j].reshape(shape)).ravel()
        for _ in range(2):  # twice: full reorthogonalisation
            h = V[: j + 1] @ w
            w -= h @ V[: j + 1]
            H[: j + 1, j] += h
        H[j + 1, j] = np.linalg.norm(w)
        if H[j + 1, j] < 1e-14:
            k = j + 1
            break
        V[j + 1] = w / H[j + 1, j]
    ritz = np.linalg.eigvals(H[:k, :k])
    return float(np.max(np.abs(ritz))), f"{k}-step Arnoldi"


__all__ = [
    "CheckOptions", "CheckResult", "NotCheckable", "RobustResult", "band_corners", "check",
    "robust_check", "spectral_radius",
]  # fmt: skip
