"""Holonomic constraints phi(q) = 0 on a robot: value, Jacobian J(q), its rate J', drift J' q'.

The thesis's (5.2)-(5.7): a surface theta(p) = 0 in task space, the forward kinematics
p = H(q), the joint-space constraint phi(q) = theta(H(q)) = 0 (5.4) of m equations, its
Jacobian J_1(q) = d phi / dq (5.5) (called J here), and the constraint force in joint space
f = J^T lambda (5.7).

Two kinds of constraint:

- :class:`FrameConstraint`: a frame of any robot (the end effector by default) on a
  :class:`Surface` (:class:`Plane`, :class:`Sphere`, :class:`Circle`), with the Jacobian
  and its rate from Pinocchio;
- :class:`FunctionConstraint`: a user's phi(q), its Jacobian by central differences unless
  given (and checked against them when given).

Sign convention (our choice, the thesis does not fix one). The surfaces are written so that
phi > 0 on the robot's side of the surface and |grad_p phi| = 1 on the surface: phi is then,
to first order, the distance to the surface in m, and the multiplier lambda of
M q'' + h = u + J^T lambda is a force in N that the surface exerts on the frame along
+grad phi. lambda > 0 means the robot presses on the surface; a desired force of 10 N is
lambda_d = 10. (Multiplying phi by a constant divides lambda by it and leaves f = J^T lambda,
the joint-space force of (5.1), unchanged.) For a :class:`FunctionConstraint`, lambda is in
N m per unit of phi.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from replearn.errors import ReplearnError, UnreachableError
from replearn.model.ik import gauss_newton
from replearn.model.robot import Robot

#: |phi| (in phi's units, m for a surface) below which a posture is on the constraint.
ON_SURFACE = 1e-6

Vector = Sequence[float] | np.ndarray
LWA = pin.LOCAL_WORLD_ALIGNED


def position_jacobian(robot: Robot, q: np.ndarray, frame: str | None = None) -> np.ndarray:
    """The linear rows of a frame's Jacobian, (3, dof), m/rad.

    (Pinocchio hands a one-joint robot's Jacobian over as a vector; this is always 3 x dof.)
    """
    return robot.frame_jacobian(q, frame).reshape(6, -1)[:3]


def _unit(v: Vector, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) < 1e-12:
        raise ReplearnError(f"{what} must be three finite numbers, not all zero; got {v}.")
    return v / np.linalg.norm(v)


def _show(v: np.ndarray) -> list[float]:
    """A vector for a message: 4 decimals, no negative zeros."""
    return (np.round(v, 4) + 0.0).tolist()


def _point(v: Vector, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ReplearnError(f"{what} must be three finite numbers (x, y, z in m); got {v}.")
    return v


# -- surfaces in task space ------------------------------------------------------------------
class Surface(ABC):
    """A surface s(p) = 0 in the world frame (k equations), p in m.

    Each equation has a unit gradient on the surface (so that lambda is in N) and is > 0 on
    the side the robot is on (:meth:`facing` turns a surface to face a point).
    """

    #: one weight per equation: 1 where the desired force presses, 0 where it is zero.
    pressing: tuple[float, ...]

    @abstractmethod
    def value(self, p: np.ndarray) -> np.ndarray:
        """s(p), (k,), m."""

    @abstractmethod
    def gradient(self, p: np.ndarray) -> np.ndarray:
        """ds/dp, (k, 3)."""

    @abstractmethod
    def hessian(self, p: np.ndarray) -> np.ndarray:
        """d^2 s / dp^2, (k, 3, 3), 1/m."""

    @abstractmethod
    def facing(self, p: np.ndarray) -> Surface:
        """The same surface, signed so that its pressing equation is >= 0 at p."""

    @property
    def equations(self) -> int:
        """k, the number of equations."""
        return len(self.pressing)


@dataclass(frozen=True)
class Plane(Surface):
    """The plane n . (p - point) = 0; the robot is on the side n points to.

    Attributes:
        point: a point of the plane, m.
        normal: unit normal (normalised here), pointing to the robot's side.
    """

    point: np.ndarray
    normal: np.ndarray
    pressing: tuple[float, ...] = (1.0,)

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", _point(self.point, "a plane's point"))
        object.__setattr__(self, "normal", _unit(self.normal, "a plane's normal"))

    def value(self, p: np.ndarray) -> np.ndarray:
        """Signed distance to the plane, m."""
        return np.array([self.normal @ (p - self.point)])

    def gradient(self, p: np.ndarray) -> np.ndarray:
        """The normal, (1, 3)."""
        return self.normal[None, :]

    def hessian(self, p: np.ndarray) -> np.ndarray:
        """Zero."""
        return np.zeros((1, 3, 3))

    def facing(self, p: np.ndarray) -> Plane:
        """Flip the normal if p is on its back."""
        return self if self.value(p)[0] >= 0 else Plane(self.point, -self.normal)

    def __str__(self) -> str:
        return f"plane through {_show(self.point)} normal {_show(self.normal)}"


@dataclass(frozen=True)
class Sphere(Surface):
    """The sphere |p - centre| = radius as sign (|p - c|^2 - r^2) / (2 r) = 0.

    This form is smooth everywhere (also at the centre), has a unit gradient on the sphere
    and equals the signed distance to first order. sign = +1 (robot outside) or -1 (inside).
    """

    centre: np.ndarray
    radius: float
    sign: float = 1.0
    pressing: tuple[float, ...] = (1.0,)

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", _point(self.centre, "a sphere's centre"))
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ReplearnError(f"a radius must be > 0 m; got {self.radius}.")
        if self.sign not in (1.0, -1.0):
            raise ReplearnError(f"sign must be +1 (outside) or -1 (inside); got {self.sign}.")

    def value(self, p: np.ndarray) -> np.ndarray:
        """(|p - c|^2 - r^2) / (2 r), times the sign, m."""
        d = p - self.centre
        return np.array([self.sign * (d @ d - self.radius**2) / (2 * self.radius)])

    def gradient(self, p: np.ndarray) -> np.ndarray:
        """sign (p - c) / r, (1, 3)."""
        return (self.sign / self.radius) * (p - self.centre)[None, :]

    def hessian(self, p: np.ndarray) -> np.ndarray:
        """sign I / r."""
        return (self.sign / self.radius) * np.eye(3)[None, :, :]

    def facing(self, p: np.ndarray) -> Sphere:
        """Inside or outside, as p is."""
        return self if self.value(p)[0] >= 0 else Sphere(self.centre, self.radius, -self.sign)

    def __str__(self) -> str:
        side = "outside" if self.sign > 0 else "inside"
        return f"sphere centre {_show(self.centre)} radius {self.radius:g} ({side})"


@dataclass(frozen=True)
class Circle(Surface):
    """The circle of ``radius`` about ``centre`` in the plane normal to ``normal``.

    Two equations: the sphere of the same centre and radius (pressing, radial) and the plane
    through the centre (no force asked along it). For a planar arm moving in that plane the
    plane equation holds identically; :class:`FrameConstraint` then drops it, and the circle
    is one equation, as in the thesis's (5.62). The default normal is the world y axis: the
    thesis arms move in the world x-z plane (arm x = world x, arm y = world z), so the
    thesis's circle x^2 + y^2 = r^2 about joint 1 is ``Circle((0, 0, 0), r)``.
    """

    centre: np.ndarray
    radius: float
    normal: np.ndarray = (0.0, 1.0, 0.0)  # type: ignore[assignment]
    sign: float = 1.0
    pressing: tuple[float, ...] = (1.0, 0.0)
    #: the radial equation and the plane equation (set in __post_init__).
    sphere: Sphere = field(init=False, repr=False, compare=False)
    plane: Plane = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", _point(self.centre, "a circle's centre"))
        object.__setattr__(self, "normal", _unit(self.normal, "a circle's normal"))
        # The two equations, made (and validated) once: value() is on the plant's hot path.
        object.__setattr__(self, "sphere", Sphere(self.centre, self.radius, self.sign))
        object.__setattr__(self, "plane", Plane(self.centre, self.normal))

    def value(self, p: np.ndarray) -> np.ndarray:
        """(radial, plane), m."""
        return np.concatenate([self.sphere.value(p), self.plane.value(p)])

    def gradient(self, p: np.ndarray) -> np.ndarray:
        """(2, 3)."""
        return np.vstack([self.sphere.gradient(p), self.plane.gradient(p)])

    def hessian(self, p: np.ndarray) -> np.ndarray:
        """(2, 3, 3)."""
        return np.concatenate([self.sphere.hessian(p), self.plane.hessian(p)])

    def facing(self, p: np.ndarray) -> Circle:
        """Inside or outside the circle, as p is."""
        if self.sphere.value(p)[0] >= 0:
            return self
        return Circle(self.centre, self.radius, self.normal, -self.sign)

    def __str__(self) -> str:
        side = "outside" if self.sign > 0 else "inside"
        return (
            f"circle centre {_show(self.centre)} radius {self.radius:g} normal "
            f"{_show(self.normal)} ({side})"
        )


# -- constraints in joint space --------------------------------------------------------------
class Constraint(ABC):
    """phi(q) = 0, m equations on the joint coordinates of a robot with ``dof`` joints."""

    #: number of equations m.
    m: int
    #: number of joint coordinates n.
    dof: int
    #: one weight per equation: the desired force is ``force * pressing`` (N).
    pressing: np.ndarray

    @abstractmethod
    def phi(self, q: np.ndarray) -> np.ndarray:
        """phi(q), (m,) (5.4)."""

    @abstractmethod
    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J(q) = d phi / dq, (m, n) (5.5)."""

    @abstractmethod
    def jacobian_rate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """J'(q, q') = dJ/dt along q' = v, (m, n)."""

    @abstractmethod
    def with_robot(self, robot: Robot) -> Constraint:
        """The same constraint on another model of the robot (same kinematics)."""

    def drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """J'(q, q') q', (m,): phi'' = J q'' + J' q'."""
        return self.jacobian_rate(q, v) @ v

    def evaluate(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(phi, J, J' q') at once (the plant's hot path)."""
        return self.phi(q), self.jacobian(q), self.drift(q, v)

    def describe(self) -> str:
        """One line: what the constraint is."""
        return f"{self.m} equation(s) on {self.dof} joints"

    def solve(
        self,
        q: np.ndarray,
        *,
        tol: float = 1e-12,
        iterations: int = 100,
        lower: np.ndarray | None = None,
        upper: np.ndarray | None = None,
    ) -> np.ndarray:
        """The posture on phi = 0 nearest q (Gauss-Newton, minimum-norm steps).

        Args:
            q: a guess, (n,).
            tol: |phi| to reach.
            iterations: at most this many steps.
            lower: lower joint limits to stay within (clipped), or None.
            upper: upper joint limits, with ``lower``.

        Raises:
            UnreachableError: phi cannot be brought to zero from q (the surface is out of reach,
                or the constraint is singular on the way); the message gives the closest
                |phi| reached.
        """
        found = gauss_newton(
            lambda x: -self.phi(x),
            self.jacobian,
            q,
            tol=tol,
            iterations=iterations,
            max_step=0.3,
            lower=lower,
            upper=upper,
            backtrack=True,
        )
        if found.converged:
            return found.q
        raise UnreachableError(
            f"cannot bring the robot onto the constraint ({self.describe()}): the closest "
            f"|phi| reached is {found.miss:.3g} (m for a surface) from the guess. The surface "
            "is probably out of reach (or behind a joint limit); move it closer to the robot."
        )

    def is_singular(self, q: np.ndarray, tol: float = 1e-8) -> bool:
        """Whether J(q) has rank < m (the m equations do not cut m independent directions)."""
        J = self.jacobian(q)
        s = np.linalg.svd(J, compute_uv=False)
        return bool(s.size < self.m or s[-1] <= tol * max(1.0, float(np.abs(J).max())))


class FrameConstraint(Constraint):
    """A frame of the robot on a surface: phi(q) = s(p(q)), J = ds/dp J_p, J' from Pinocchio.

    Args:
        robot: the robot (only its kinematics is used).
        surface: where the frame must stay.
        frame: the frame's name (default the robot's end-effector frame).

    Equations that hold identically for this robot (the plane of a :class:`Circle` when the
    frame can only move in that plane: a planar arm) are dropped, so that the constraint
    stays regular. An equation that cannot be met at all (the frame moves only in a plane
    that the surface does not cut) is a ReplearnError.
    """

    def __init__(self, robot: Robot, surface: Surface, frame: str | None = None) -> None:
        self.robot = robot
        self.surface = surface
        self.frame = frame if frame is not None else robot.ee_frame
        self._fid = robot._frame_id(self.frame)
        self.dof = robot.dof
        rows = self._needed_rows()
        #: which of the surface's equations are kept (all but those the frame always meets).
        self.rows = rows
        self.m = len(rows)
        self.pressing = np.asarray(surface.pressing, float)[rows]
        # The equations kept, as a surface of their own (a planar arm's circle is a sphere).
        self._active = surface.sphere if isinstance(surface, Circle) and rows == [0] else surface

    def _needed_rows(self) -> list[int]:
        """Drop the equations the frame satisfies whatever the joints do (checked by sampling)."""
        robot = self.robot
        rng = np.random.default_rng(1)
        lo = np.where(np.isfinite(robot.limits.lower), robot.limits.lower, -np.pi)
        hi = np.where(np.isfinite(robot.limits.upper), robot.limits.upper, np.pi)
        postures = [robot.reference] + [rng.uniform(lo, hi) for _ in range(6)]
        rows = []
        for k in range(self.surface.equations):
            moves = False
            stuck_at = []
            for q in postures:
                p = robot.frame_position(q, self.frame)
                g = self.surface.gradient(p)[k]
                Jp = position_jacobian(robot, q, self.frame)
                if np.linalg.norm(g @ Jp) > 1e-9:
                    moves = True
                    break
                stuck_at.append(self.surface.value(p)[k])
            if moves or not isinstance(self.surface, Circle) or k == 0:
                rows.append(k)
            elif max(abs(v) for v in stuck_at) > ON_SURFACE:
                raise ReplearnError(
                    f"{robot.name}: frame '{self.frame}' moves only in a plane that does not "
                    f"hold the {self.surface}; put the circle in the robot's plane of motion "
                    f"(|offset| = {max(abs(v) for v in stuck_at):.3g} m)."
                )
        return rows

    def with_robot(self, robot: Robot) -> FrameConstraint:
        """The same surface and frame on another model of the robot."""
        return FrameConstraint(robot, self.surface, self.frame)

    def describe(self) -> str:
        """E.g. "frame 'tip' on plane through ... (1 equation)"."""
        return f"frame '{self.frame}' on {self.surface} ({self.m} equation{'s' * (self.m > 1)})"

    # Pinocchio, bound for speed: one forward-kinematics pass gives p, J and the drift.
    def _kinematics(self, q: np.ndarray, v: np.ndarray | None) -> tuple[np.ndarray, ...]:
        model, data = self.robot.model, self.robot.data
        cfg = self.robot.configuration(q)
        if v is None:
            pin.forwardKinematics(model, data, cfg)
        else:
            pin.forwardKinematics(model, data, cfg, v, np.zeros(self.dof))
        pin.computeJointJacobians(model, data, cfg)
        pin.updateFramePlacement(model, data, self._fid)
        p = data.oMf[self._fid].translation.copy()
        Jp = pin.getFrameJacobian(model, data, self._fid, LWA).reshape(6, -1)[:3]
        if v is None:
            return p, Jp
        acc = pin.getFrameClassicalAcceleration(model, data, self._fid, pin.LOCAL_WORLD_ALIGNED)
        return p, Jp, acc.linear.copy()

    def position(self, q: np.ndarray) -> np.ndarray:
        """World position of the frame, m."""
        model, data = self.robot.model, self.robot.data
        pin.forwardKinematics(model, data, self.robot.configuration(q))
        return pin.updateFramePlacement(model, data, self._fid).translation.copy()

    def phi(self, q: np.ndarray) -> np.ndarray:
        """s(p(q)) on the kept equations, m."""
        return self._active.value(self.position(q))

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """ds/dp J_p, (m, n), m/rad."""
        p, Jp = self._kinematics(q, None)
        return self._active.gradient(p) @ Jp

    def jacobian_rate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(p'^T d^2s/dp^2) J_p + ds/dp J_p', (m, n)."""
        model, data = self.robot.model, self.robot.data
        cfg = self.robot.configuration(q)
        pin.computeJointJacobiansTimeVariation(model, data, cfg, v)
        pin.updateFramePlacement(model, data, self._fid)
        p = data.oMf[self._fid].translation.copy()
        Jp = pin.getFrameJacobian(model, data, self._fid, LWA).reshape(6, -1)[:3]
        dJp = pin.getFrameJacobianTimeVariation(model, data, self._fid, LWA).reshape(6, -1)[:3]
        pdot = Jp @ v
        surface = self._active
        return (surface.hessian(p) @ pdot) @ Jp + surface.gradient(p) @ dJp

    def evaluate(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(phi, J, J' q') from one kinematics pass: drift = ds/dp a_0 + p'^T (d^2s/dp^2) p'."""
        p, Jp, acc = self._kinematics(q, v)
        surface = self._active
        pdot = Jp @ v
        G = surface.gradient(p)
        return surface.value(p), G @ Jp, G @ acc + (surface.hessian(p) @ pdot) @ pdot

    def drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """J' q', (m,), m/s^2."""
        return self.evaluate(q, v)[2]


class FunctionConstraint(Constraint):
    """A user's phi(q) = 0, with its Jacobian numerically unless given.

    Args:
        phi: q (n,) -> (m,).
        dof: n.
        jacobian: q -> (m, n), or None for central differences. When given, it is checked
            against central differences at ``check_at`` (and a few seeded random postures
            around it) and refused if they disagree.
        jacobian_rate: (q, v) -> dJ/dt (m, n), or None for a central difference of J along v.
        name: for messages.
        check_at: posture(s) for the Jacobian check (default zeros).
        pressing: desired-force weights per equation (default all 1).

    lambda is then in (N m) per unit of phi (N for phi in m).
    """

    def __init__(
        self,
        phi: Callable[[np.ndarray], np.ndarray],
        dof: int,
        jacobian: Callable[[np.ndarray], np.ndarray] | None = None,
        jacobian_rate: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
        *,
        name: str = "phi",
        check_at: np.ndarray | None = None,
        pressing: Vector | None = None,
        step: float = 1e-6,
    ) -> None:
        self._phi, self._jac, self._rate = phi, jacobian, jacobian_rate
        self.dof, self.name, self.step = int(dof), name, step
        q0 = np.zeros(self.dof) if check_at is None else np.asarray(check_at, float)
        value = np.atleast_1d(np.asarray(phi(q0), float))
        if value.ndim != 1 or not np.all(np.isfinite(value)):
            raise ReplearnError(
                f"constraint '{name}': phi(q) must return m finite numbers; got {value}."
            )
        self.m = value.size
        self.pressing = np.ones(self.m) if pressing is None else np.asarray(pressing, float)
        if self.pressing.shape != (self.m,):
            raise ReplearnError(
                f"constraint '{name}': pressing needs one weight per equation ({self.m})."
            )
        if jacobian is not None:
            self._check_jacobian(q0)

    def _numeric_jacobian(self, q: np.ndarray) -> np.ndarray:
        h = self.step * (1.0 + np.abs(q))
        cols = []
        for j in range(self.dof):
            dq = np.zeros(self.dof)
            dq[j] = h[j]
            cols.append((self.phi(q + dq) - self.phi(q - dq)) / (2 * h[j]))
        return np.stack(cols, axis=1)

    def _check_jacobian(self, q0: np.ndarray) -> None:
        assert self._jac is not None
        rng = np.random.default_rng(2)
        for q in [q0] + [q0 + 0.3 * rng.standard_normal(self.dof) for _ in range(3)]:
            given = np.asarray(self._jac(q), float)
            if given.shape != (self.m, self.dof):
                raise ReplearnError(
                    f"constraint '{self.name}': its Jacobian must be ({self.m}, {self.dof}); "
                    f"got {given.shape}."
                )
            numeric = self._numeric_jacobian(q)
            err = float(np.abs(given - numeric).max())
            if err > 1e-5 * (1.0 + float(np.abs(numeric).max())):
                raise ReplearnError(
                    f"constraint '{self.name}': the Jacobian given differs from central "
                    f"differences of phi by {err:.3g} at q = {np.round(q, 4).tolist()}; fix "
                    "it, or leave it out to have it computed numerically."
                )

    def phi(self, q: np.ndarray) -> np.ndarray:
        """The user's phi."""
        return np.atleast_1d(np.asarray(self._phi(q), float))

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """The user's Jacobian, or central differences."""
        if self._jac is not None:
            return np.asarray(self._jac(q), float).reshape(self.m, self.dof)
        return self._numeric_jacobian(q)

    def jacobian_rate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The user's J', or (J(q + h v) - J(q - h v)) / 2h."""
        if self._rate is not None:
            return np.asarray(self._rate(q, v), float).reshape(self.m, self.dof)
        speed = float(np.linalg.norm(v))
        if speed == 0.0:
            return np.zeros((self.m, self.dof))
        h = 1e-5 / speed
        return (self.jacobian(q + h * v) - self.jacobian(q - h * v)) / (2 * h)

    def with_robot(self, robot: Robot) -> FunctionConstraint:
        """A joint-space phi does not depend on the inertias: itself."""
        if robot.dof != self.dof:
            raise ReplearnError(
                f"constraint '{self.name}' is on {self.dof} joints; {robot.name} has {robot.dof}."
            )
        return self

    def describe(self) -> str:
        """Name and size."""
        return f"'{self.name}' ({self.m} equation{'s' * (self.m > 1)} on {self.dof} joints)"


class Stacked(Constraint):
    """Several constraints at once: phi = (phi_1, phi_2, ...)."""

    def __init__(self, parts: Sequence[Constraint]) -> None:
        if not parts:
            raise ReplearnError("Stacked needs at least one constraint.")
        dofs = {c.dof for c in parts}
        if len(dofs) != 1:
            raise ReplearnError(f"stacked constraints must be on the same joints; got {dofs}.")
        self.parts = list(parts)
        self.dof = parts[0].dof
        self.m = sum(c.m for c in parts)
        self.pressing = np.concatenate([c.pressing for c in parts])

    def phi(self, q: np.ndarray) -> np.ndarray:
        """All values."""
        return np.concatenate([c.phi(q) for c in self.parts])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """All rows."""
        return np.vstack([c.jacobian(q) for c in self.parts])

    def jacobian_rate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """All rows."""
        return np.vstack([c.jacobian_rate(q, v) for c in self.parts])

    def evaluate(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All parts' (phi, J, drift)."""
        out = [c.evaluate(q, v) for c in self.parts]
        return tuple(np.concatenate([o[i] for o in out]) for i in range(3))  # type: ignore[return-value]

    def with_robot(self, robot: Robot) -> Stacked:
        """Every part on the other model."""
        return Stacked([c.with_robot(robot) for c in self.parts])

    def describe(self) -> str:
        """The parts."""
        return " and ".join(c.describe() for c in self.parts)
