"""A robot held on a holonomic constraint: M q'' + h = u + J^T lambda, phi(q) = 0 (5.1), (5.7).

At each derivative call the accelerations and the multiplier come from the KKT system with
the mass matrix,

    [M  J^T] [ q''   ]   [ u - h                                      ]
    [J  0  ] [-lambda] = [ -J' q' - 2 w J q' - w^2 phi                 ],

whose last row is phi'' + 2 w phi' + w^2 phi = 0 (Baumgarte's stabilisation, w = 50 rad/s,
critically damped: our choice). After each step :meth:`ConstrainedPlant.project` puts the
state back on phi = 0, J q' = 0 (Gauss-Newton on q, then the velocity's normal part
removed), so that |phi| stays at round-off level (< 1e-12) rather than at the integrator's
error. Either one alone keeps |phi| well below 1e-5 over a 2 s trial at dt = 1 ms (see the
tests).

The plant measures the contact force lambda (N for a surface; sign convention in
:mod:`replearn.model.constraints`: lambda > 0 is the robot pressing on the surface). The sample
taken at t_i is lambda(x_i, u_{i-1}): on a rigid constraint the force follows the command at
once, and the sensor reads it under the command held over the step that ends at t_i (u = 0
before the first command).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from replearn.errors import ReplearnError
from replearn.model.constraints import ON_SURFACE, Constraint
from replearn.model.robot import Robot
from replearn.options import expand
from replearn.plants.base import Measurement, Plant

#: Baumgarte's w, rad/s (our choice: fast against the motion, slow against 1/dt).
BAUMGARTE = 50.0

#: |J q'| (m/s for a surface) of the desired start velocity still projected onto the surface.
START_VELOCITY_TOLERANCE = 1e-4


class ConstrainedPlant(Plant):
    """A rigid robot whose configuration stays on phi(q) = 0; it measures q, q' and lambda.

    Args:
        robot: the true robot.
        constraint: phi(q) = 0 (built on ``robot`` or a robot of the same kinematics).
        stabilisation: Baumgarte's w (rad/s); 0 for none.
        projection: put the state back on the constraint after each step.
    """

    def __init__(
        self,
        robot: Robot,
        constraint: Constraint,
        *,
        stabilisation: float = BAUMGARTE,
        projection: bool = True,
    ) -> None:
        if constraint.dof != robot.dof:
            raise ReplearnError(
                f"the constraint is on {constraint.dof} joints; {robot.name} has {robot.dof}."
            )
        if not stabilisation >= 0:
            raise ReplearnError(f"stabilisation must be >= 0 rad/s; got {stabilisation}.")
        self.robot = robot
        self.constraint = constraint.with_robot(robot)
        self.stabilisation = float(stabilisation)
        self.projection = bool(projection)
        self._n = robot.dof
        self._model, self._data = robot.model, robot.data
        self._cfg = robot.configuration
        self._lower = np.tril_indices(self._n, -1)

    kind = "constrained"
    equations = expand("(5.1)", "(5.7)")

    @property
    def spec(self) -> Constraint:
        """What a controller may know: the constraint phi(q) = 0 (with its frame and surface)."""
        return self.constraint

    def with_robot(self, robot: Robot) -> ConstrainedPlant:
        """The same constraint and settings around another robot (another payload)."""
        return ConstrainedPlant(
            robot,
            self.constraint,
            stabilisation=self.stabilisation,
            projection=self.projection,
        )

    # -- dynamics --------------------------------------------------------------------------
    def accelerations(
        self, q: np.ndarray, v: np.ndarray, u: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q'', lambda) from the KKT system of the module docstring.

        lambda = (J M^-1 J^T)^-1 (b - J M^-1 (u - h)), q'' = M^-1 (u - h + J^T lambda), with
        b = -J' q' - 2 w J q' - w^2 phi.
        """
        model, data = self._model, self._data
        cfg = self._cfg(q)
        Minv = pin.computeMinverse(model, data, cfg)
        Minv[self._lower] = Minv.T[self._lower]  # Pinocchio fills the upper triangle
        h = pin.nonLinearEffects(model, data, cfg, v)
        phi, J, drift = self.constraint.evaluate(q, v)
        w = self.stabilisation
        b = -drift - 2.0 * w * (J @ v) - w * w * phi
        a_free = Minv @ (u - h)
        MJt = Minv @ J.T
        S = J @ MJt
        rhs = b - J @ a_free
        lam = rhs / S[0, 0] if S.shape == (1, 1) else np.linalg.solve(S, rhs)
        return a_free + MJt @ lam, lam

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(q', q'') on the constraint."""
        n = self._n
        out = np.empty(2 * n)
        out[:n] = x[n:]
        out[n:] = self.accelerations(x[:n], x[n:], u)[0]
        return out

    def contact_force(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """lambda (m,) in state x under the command u (N for a surface)."""
        n = self._n
        return self.accelerations(x[:n], x[n:], u)[1]

    def measure(self, x: np.ndarray, u: np.ndarray) -> Measurement:
        """Link q, q' and the contact force lambda."""
        n = self._n
        return Measurement(x[:n].copy(), x[n:].copy(), force=self.contact_force(x, u))

    # -- staying on the constraint ---------------------------------------------------------
    def initial_state(
        self, q0: np.ndarray, v0: np.ndarray, a0: np.ndarray | None = None
    ) -> np.ndarray:
        """X = (q0, q0') checked to be on the constraint and regular there.

        Raises:
            ReplearnError: q0 is off the constraint (|phi| > 1e-6), the constraint is
                singular at q0, or v0 leaves the surface (|J v0| > 1e-4).
        """
        q0 = np.asarray(q0, float)
        v0 = np.asarray(v0, float)
        c = self.constraint
        off = float(np.max(np.abs(c.phi(q0))))
        if off > ON_SURFACE:
            raise ReplearnError(
                f"{self.robot.name} starts off the constraint ({c.describe()}): |phi| = "
                f"{off:.3g} (m for a surface). Start the motion on it (constraint.solve(q0) "
                "finds a posture there), and keep --initial-error at 0 on a constrained plant."
            )
        if c.is_singular(q0):
            raise ReplearnError(
                f"the constraint ({c.describe()}) is singular at the start "
                f"{np.round(q0, 4).tolist()}: its Jacobian has rank < {c.m}, so the contact "
                "force is not defined. Start from a posture where the frame can move across "
                "the surface."
            )
        q0 = c.solve(q0)
        J = c.jacobian(q0)
        leave = float(np.max(np.abs(J @ v0)))
        if leave > START_VELOCITY_TOLERANCE:
            raise ReplearnError(
                f"the start velocity leaves the constraint: |J q'| = {leave:.3g}; start at "
                "rest or moving along the surface."
            )
        v0 = v0 - np.linalg.lstsq(J, J @ v0, rcond=None)[0]
        return np.concatenate([q0, v0])

    def project(self, x: np.ndarray) -> np.ndarray:
        """Back onto phi = 0 (min-norm Gauss-Newton on q) and J q' = 0 (min-norm on q')."""
        if not self.projection:
            return x
        n = self._n
        q, v = x[:n].copy(), x[n:].copy()
        c = self.constraint
        for _ in range(3):
            phi = c.phi(q)
            J = c.jacobian(q)
            if np.max(np.abs(phi)) < 1e-13:
                break
            q -= np.linalg.lstsq(J, phi, rcond=None)[0]
        v -= np.linalg.lstsq(J, J @ v, rcond=None)[0]
        return np.concatenate([q, v])
