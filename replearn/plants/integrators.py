"""Fixed-step integrators of x' = f(x, u) with the command held over the step."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from replearn.errors import ReplearnError
from replearn.plants.base import Plant

Step = Callable[[Plant, np.ndarray, np.ndarray, float], np.ndarray]


def rk4(plant: Plant, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """One classical Runge-Kutta step (four derivative evaluations), error O(dt^5)."""
    f = plant.derivative
    k1 = f(x, u)
    k2 = f(x + (0.5 * dt) * k1, u)
    k3 = f(x + (0.5 * dt) * k2, u)
    k4 = f(x + dt * k3, u)
    return x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def semi_implicit_euler(plant: Plant, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """Symplectic Euler: velocities first, then positions with the new velocities (one call)."""
    n = x.size // 2
    a = plant.derivative(x, u)[n:]
    out = np.empty_like(x)
    out[n:] = x[n:] + dt * a
    out[:n] = x[:n] + dt * out[n:]
    return out


def split(step: Step, parts: int) -> Step:
    """``step`` taken ``parts`` times over dt / parts, the command held throughout."""

    def stepped(plant: Plant, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        h = dt / parts
        for _ in range(parts):
            x = step(plant, x, u, h)
        return x

    return stepped


INTEGRATORS: dict[str, Step] = {"rk4": rk4, "euler": semi_implicit_euler}


def integrator(name: str) -> Step:
    """The integrator called ``name`` ('rk4' or 'euler')."""
    try:
        return INTEGRATORS[name]
    except KeyError:
        raise ReplearnError(
            f"unknown integrator '{name}'; choose one of {', '.join(INTEGRATORS)}."
        ) from None
