"""The McClamroch-Wang reduced form of a constrained robot, (5.8)-(5.28), for any constraint.

Readings of the thesis, our choices and what was measured: ``docs/readings.md``
(replearn.model.reduced_form).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from replearn.errors import ReplearnError
from replearn.model.constraints import Constraint
from replearn.model.robot import Robot


def slotine_li_regressor(
    model: Robot, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray, v_ref: np.ndarray
) -> np.ndarray:
    """Y*(q, q', a_ref, v_ref) with Y* theta = M(q) a_ref + C(q, q') v_ref + g(q), (n, 10 nb).

    theta is ``model.parameters`` (Pinocchio's order). Exact, from three joint-torque
    regressors; see docs/readings.md.
    """
    zero = np.zeros_like(v)
    return model.regressor(q, zero, a_ref) + 0.25 * (
        model.regressor(q, v + v_ref, zero) - model.regressor(q, v - v_ref, zero)
    )


def choose_partition(constraint: Constraint, postures: Sequence[np.ndarray]) -> np.ndarray:
    """The m constrained joints: d phi / d q_1 best conditioned over the postures.

    Candidates are the column pivots of a QR factorisation of J at up to 12 postures; the one
    with the largest smallest singular value of J[:, q_1] over all postures wins.

    Raises:
        ReplearnError: J[:, q_1] is singular somewhere for every candidate.
    """
    import scipy.linalg

    qs = [np.asarray(q, float) for q in postures]
    rows = np.linspace(0, len(qs) - 1, min(12, len(qs))).round().astype(int)
    jacobians = [constraint.jacobian(qs[i]) for i in rows]
    m = constraint.m
    candidates = []
    for J in jacobians:
        piv = tuple(sorted(scipy.linalg.qr(J, pivoting=True, mode="r")[1][:m]))
        if piv not in candidates:
            candidates.append(piv)

    def worst(c: tuple[int, ...]) -> float:
        return min(float(np.linalg.svd(J[:, list(c)], compute_uv=False)[-1]) for J in jacobians)

    best = max(candidates, key=worst)
    scale = max(float(np.abs(J).max()) for J in jacobians)
    if worst(best) <= 1e-6 * max(scale, 1e-12):
        raise ReplearnError(
            f"the constraint ({constraint.describe()}) is singular along the motion: no choice "
            "of constrained joints has an invertible d phi / d q_1 everywhere. Move the "
            "surface or the motion away from the singular posture."
        )
    return np.array(best, dtype=int)


@dataclass
class ReducedState:
    """Everything the reduced form gives at one state (x, x').

    Attributes:
        x, xdot: reduced coordinates and velocities (joint order), (n,).
        q, v: the joint state they stand for, (n,).
        q_surface: Q(0, x_2), the point of the surface T is evaluated at, (n,).
        T, T_dot: (5.13) and its time derivative along x', (n, n).
        J: the constraint Jacobian at q_surface, (m, n).
    """

    x: np.ndarray
    xdot: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_surface: np.ndarray
    T: np.ndarray
    T_dot: np.ndarray
    J: np.ndarray


class ReducedForm:
    """(5.8)-(5.26) for one constraint and one partition of the joints.

    Args:
        constraint: phi(q) = 0.
        postures: postures where the partition must be regular (the desired motion), or a
            single posture.
        constrained: the m constrained joints q_1 by index; default :func:`choose_partition`.
    """

    def __init__(
        self,
        constraint: Constraint,
        postures: np.ndarray | Sequence[np.ndarray],
        constrained: Sequence[int] | None = None,
    ) -> None:
        self.constraint = constraint
        self.n, self.m = constraint.dof, constraint.m
        if self.m >= self.n:
            raise ReplearnError(
                f"the constraint ({constraint.describe()}) has {self.m} equation(s) on "
                f"{self.n} joint(s): it leaves the robot no motion along the surface. Use a "
                "robot with more joints or fewer equations."
            )
        qs = np.atleast_2d(np.asarray(postures, float))
        if constrained is None:
            c = choose_partition(constraint, list(qs))
        else:
            c = np.array(sorted(constrained), dtype=int)
            if (
                c.size != self.m
                or len(set(c.tolist())) != self.m
                or c.min() < 0
                or c.max() >= self.n
            ):
                raise ReplearnError(
                    f"constrained joints must be {self.m} distinct indices in 0..{self.n - 1}; "
                    f"got {list(constrained)}."
                )
        self.constrained = c
        self.free = np.array([j for j in range(self.n) if j not in set(c.tolist())], dtype=int)
        self._guess = qs[0][c].copy()

    # -- (5.9): q_1 = Omega(q_2) ---------------------------------------------------------
    def omega(
        self, q2: np.ndarray, guess: np.ndarray | None = None, tol: float = 1e-14
    ) -> np.ndarray:
        """Omega(q_2): the constrained joints that put the robot on the surface, (m,).

        Newton's method on phi(q_1, q_2) = 0 from ``guess`` (default the last solution).

        Raises:
            ReplearnError: no convergence (no posture on the surface with these free joints).
        """
        c, f = self.constrained, self.free
        q = np.empty(self.n)
        q[f] = q2
        q[c] = self._guess if guess is None else guess
        for _ in range(30):
            phi = self.constraint.phi(q)
            if np.max(np.abs(phi)) < tol:
                break
            J1 = self.constraint.jacobian(q)[:, c]
            q[c] -= np.linalg.solve(J1, phi)
        else:
            if np.max(np.abs(self.constraint.phi(q))) > 1e3 * tol:
                raise ReplearnError(
                    "Omega(q_2) (5.9): no posture on the constraint "
                    f"({self.constraint.describe()}) "
                    f"with free joints {np.round(q2, 4).tolist()}; the motion leaves the part "
                    "of the surface the robot reaches with these joints."
                )
        self._guess = q[c].copy()
        return q[c].copy()

    def surface_posture(self, x2: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Q(0, x_2) = (Omega(x_2), x_2), a posture on the surface, (n,)."""
        q = np.empty(self.n)
        q[self.free] = x2
        q[self.constrained] = self.omega(x2, guess)
        return q

    # -- (5.10)-(5.16) ---------------------------------------------------------------------
    def _W(self, J: np.ndarray) -> np.ndarray:
        """dOmega/dq_2 = -(d phi/d q_1)^-1 d phi/d q_2, (m, n - m) (5.14)."""
        return -np.linalg.solve(J[:, self.constrained], J[:, self.free])

    def transform(self, x2: np.ndarray, x2dot: np.ndarray | None = None, guess=None):
        """(q_surface, J, T, T') at x_2 (and x_2'; T' is zero without it).

        T' = [[0, W'], [0, 0]] with W' = -J_1^-1 (J_1' W + J_2'), J' along q_surface' =
        T[:, f] x_2' (the time derivative of (5.14) on the surface).
        """
        c, f = self.constrained, self.free
        qs = self.surface_posture(x2, guess)
        J = self.constraint.jacobian(qs)
        W = self._W(J)
        T = np.eye(self.n)
        T[np.ix_(c, f)] = W
        T_dot = np.zeros((self.n, self.n))
        if x2dot is not None:
            vs = T[:, f] @ x2dot
            dJ = self.constraint.jacobian_rate(qs, vs)
            T_dot[np.ix_(c, f)] = -np.linalg.solve(J[:, c], dJ[:, c] @ W + dJ[:, f])
        return qs, J, T, T_dot

    def to_reduced(self, q: np.ndarray, v: np.ndarray) -> ReducedState:
        """x = X(q) (5.10) and x' = T^-1 q' (5.15), with T, T' there."""
        c, f = self.constrained, self.free
        q, v = np.asarray(q, float), np.asarray(v, float)
        # x_2' = q_2', so T' is known before x_1' is.
        qs, J, T, T_dot = self.transform(q[f], v[f], guess=q[c])
        x = q.copy()
        x[c] = q[c] - qs[c]
        xdot = v.copy()
        xdot[c] = v[c] - T[np.ix_(c, f)] @ v[f]
        return ReducedState(x, xdot, q, v, qs, T, T_dot, J)

    def to_joint(self, x: np.ndarray, xdot: np.ndarray) -> ReducedState:
        """q = Q(x) (5.11) and q' = T x' (5.15)."""
        c, f = self.constrained, self.free
        x, xdot = np.asarray(x, float), np.asarray(xdot, float)
        qs, J, T, T_dot = self.transform(x[f], xdot[f])
        q = qs.copy()
        q[c] += x[c]
        return ReducedState(x, xdot, q, T @ xdot, qs, T, T_dot, J)

    # -- (5.17)-(5.26) ---------------------------------------------------------------------
    def dynamics(
        self, model: Robot, state: ReducedState
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, G) of (5.18) at the state, for the robot ``model``."""
        T, Td = state.T, state.T_dot
        M = model.mass_matrix(state.q)
        C = model.coriolis_matrix(state.q, state.v)
        g = model.gravity(state.q)
        return T.T @ M @ T, T.T @ C @ T + T.T @ M @ Td, T.T @ g

    def regressor(
        self, model: Robot, state: ReducedState, a_ref: np.ndarray, v_ref: np.ndarray
    ) -> np.ndarray:
        """Y of (5.24)-(5.26): Y theta = A a_ref + B v_ref + G, (n, p).

        Args:
            model: gives the regressor's structure (theta = model.parameters for that model).
            state: from :meth:`to_reduced` or :meth:`to_joint`.
            a_ref: reduced reference acceleration (x'' in (5.24), z' in (5.33)-(5.34)).
            v_ref: reduced reference velocity (x' in (5.24), z in (5.33)-(5.34)).
        """
        T, Td = state.T, state.T_dot
        v1 = T @ a_ref + Td @ v_ref
        v2 = T @ v_ref
        return T.T @ slotine_li_regressor(model, state.q, state.v, v1, v2)

    @staticmethod
    def torque(state: ReducedState, w: np.ndarray) -> np.ndarray:
        """The joint torque u with T^T u = w (T is unit block-triangular, always invertible)."""
        return np.linalg.solve(state.T.T, w)
