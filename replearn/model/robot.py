"""A serial robot loaded into Pinocchio, with the dynamics the thesis's controllers use.

Coordinates: every public function here takes joint coordinates ``q`` with one entry per
degree of freedom (``dof = model.nv``): angles in rad for revolute and continuous joints,
metres for prismatic ones. Pinocchio stores a continuous joint as (cos, sin), so its
configuration vector can be longer (``nq > nv``, the Kinova arm); :meth:`Robot.configuration`
maps our coordinates to Pinocchio's, and nothing else in replearn needs to know.

The equation of motion is the thesis's (4.1): ``M(q) q'' + C(q, q') q' + g(q) = u``.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from replearn.errors import ReplearnError

_FRAME_HINTS = ("tcp", "tool0", "end_effector", "ee_link", "link_eef", "ee", "tip", "hand")


@dataclass(frozen=True)
class Limits:
    """Joint limits read from the URDF, one entry per degree of freedom.

    Attributes:
        lower: lowest position (rad or m); -inf where the joint is unbounded.
        upper: highest position (rad or m); +inf where unbounded.
        velocity: largest speed (rad/s or m/s); +inf where the URDF gives none.
        effort: largest torque or force (N m or N); +inf where the URDF gives none.
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    @property
    def has_effort(self) -> bool:
        """Whether the URDF limits the effort of at least one joint."""
        return bool(np.any(np.isfinite(self.effort)))


class Robot:
    """A fixed-base serial robot: Pinocchio model and data, an end-effector frame, limits.

    Make one with :func:`replearn.load_robot`. A Robot is cheap to copy with other inertial
    parameters (:meth:`nominal`, :meth:`with_payload`), which is how a controller's model is
    made to differ from the true plant.

    Attributes:
        locked: (names of the joints held fixed, the full-model configuration they are held
            at), or None.
        auto_locked: the joints among ``locked`` that load_robot locked on its own because
            their names say they move a gripper ("finger", "gripper"); empty if none. Keep
            them moving with ``load_robot(..., lock_gripper=False)``.
    """

    def __init__(
        self,
        model: pin.Model,
        name: str,
        *,
        source: str | None = None,
        ee_frame: str | None = None,
        reference: np.ndarray | None = None,
        package_dirs: Sequence[str] = (),
        locked: tuple[tuple[str, ...], np.ndarray] | None = None,
        auto_locked: Sequence[str] = (),
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.name = name
        self.source = source
        self.package_dirs = tuple(package_dirs)
        # (names of the joints locked, full-model configuration they were locked at):
        # what the viewer needs to rebuild the same reduced geometry.
        self.locked = locked
        # Joints locked without being asked for (names with "finger" or "gripper"): the
        # command line names them; load_robot(..., lock_gripper=False) keeps them moving.
        self.auto_locked = tuple(auto_locked)
        self.dof = model.nv
        self._continuous = [(j.idx_q, j.idx_v) for j in model.joints[1:] if j.nq == 2 and j.nv == 1]
        # Index maps of configuration(): angles of continuous joints go to (cos, sin), the
        # coordinates of every other joint (nq = nv) are copied.
        self._cont_q = np.array([jq for jq, _ in self._continuous], dtype=int)
        self._cont_v = np.array([jv for _, jv in self._continuous], dtype=int)
        plain = [j for j in model.joints[1:] if j.nq == j.nv]
        self._plain_q = np.array([j.idx_q + k for j in plain for k in range(j.nq)], dtype=int)
        self._plain_v = np.array([j.idx_v + k for j in plain for k in range(j.nv)], dtype=int)
        self.ee_frame = ee_frame if ee_frame is not None else _default_frame(model)
        if not model.existFrame(self.ee_frame):
            names = [f.name for f in model.frames]
            raise ReplearnError(
                f"{name}: no frame named '{self.ee_frame}'. Frames: {', '.join(names)}."
            )
        self.ee_frame_id = _find_frame(model, self.ee_frame)
        self._frame_ids: dict[str, int] = {}
        self.limits = _limits(model, self._continuous)
        self.reference = (
            np.asarray(reference, dtype=float)
            if reference is not None
            else _middle_of_limits(self.limits)
        )
        self.joint_names = [model.names[i] for i in range(1, model.njoints)]

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, dof={self.dof}, ee_frame={self.ee_frame!r})"

    # -- coordinates ---------------------------------------------------------------------
    def configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration vector (length nq) for joint coordinates ``q`` (length nv).

        Raises:
            ReplearnError: ``q`` does not hold one number per degree of freedom.
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (self.dof,):
            raise ReplearnError(
                f"{self.name}: joint coordinates need one value per degree of freedom "
                f"({self.dof}: {', '.join(self.joint_names)}); got shape {q.shape}."
            )
        if not self._continuous:
            return q
        out = np.empty(self.model.nq)
        out[self._plain_q] = q[self._plain_v]
        angles = q[self._cont_v]
        out[self._cont_q] = np.cos(angles)
        out[self._cont_q + 1] = np.sin(angles)
        return out

    def configurations(self, q: np.ndarray) -> np.ndarray:
        """:meth:`configuration` of each row of ``q`` (samples, dof): (samples, nq)."""
        q = np.asarray(q, dtype=float).reshape(-1, self.dof)
        if not self._continuous:
            return q
        out = np.empty((q.shape[0], self.model.nq))
        out[:, self._plain_q] = q[:, self._plain_v]
        angles = q[:, self._cont_v]
        out[:, self._cont_q] = np.cos(angles)
        out[:, self._cont_q + 1] = np.sin(angles)
        return out

    # -- dynamics (4.1) ------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q) by the composite rigid body algorithm, (dof, dof)."""
        M = pin.crba(self.model, self.data, self.configuration(q))
        rows, cols = _upper_of(M.shape[0])
        # the upper triangle mirrored; + 0.0 as np.triu(M) + np.triu(M, 1).T adds (-0.0 -> 0.0)
        return M[rows, cols] + 0.0

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis matrix C(q, q') of (4.1), the one for which M' - 2C is skew-symmetric."""
        return pin.computeCoriolisMatrix(self.model, self.data, self.configuration(q), v).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque g(q) of (4.1), N m (or N)."""
        return pin.computeGeneralizedGravity(self.model, self.data, self.configuration(q)).copy()

    def gravity_jacobian(self, q: np.ndarray) -> np.ndarray:
        """D g / dq (dof, dof) of the gravity torque, N m/rad (Pinocchio's analytic derivative)."""
        cfg = self.configuration(q)
        return pin.computeGeneralizedGravityDerivatives(self.model, self.data, cfg).copy()

    def nonlinear_effects(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, q') q' + g(q), N m."""
        return pin.nonLinearEffects(self.model, self.data, self.configuration(q), v).copy()

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Torque u = M(q) a + C(q, q') q' + g(q) by RNEA, N m."""
        return pin.rnea(self.model, self.data, self.configuration(q), v, a).copy()

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Acceleration q'' = M^-1 (u - C q' - g) by the articulated body algorithm, rad/s^2."""
        return pin.aba(self.model, self.data, self.configuration(q), v, u).copy()

    def regressor(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Joint-torque regressor Y(q, q', q'') with Y theta = u (the linearity of Property 1)."""
        Y = pin.computeJointTorqueRegressor(self.model, self.data, self.configuration(q), v, a)
        # Pinocchio hands a one-row matrix back as a vector (one-dof robots): keep it 2-D.
        return np.array(Y).reshape(self.dof, -1)

    def regressors(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """:meth:`regressor` at each row of q, v, a (S, dof), stacked: (S dof, 10 bodies)."""
        q = self.configurations(q)
        S, n = v.shape
        Y = np.empty((S, n, 10 * (self.model.njoints - 1)))
        regressor = pin.computeJointTorqueRegressor
        model, data = self.model, self.data
        v, a = np.ascontiguousarray(v, float), np.ascontiguousarray(a, float)
        for i in range(S):
            Y[i] = regressor(model, data, q[i], v[i], a[i])
        return Y.reshape(S * n, -1)

    @property
    def prismatic(self) -> tuple[bool, ...]:
        """Per degree of freedom, whether its joint is prismatic (coordinates in m, not rad)."""
        kinds = [False] * self.dof
        for joint in self.model.joints[1:]:
            if 0 <= joint.idx_v < self.dof and joint.nv == 1:
                kinds[joint.idx_v] = joint.shortname().startswith("JointModelP")
        return tuple(kinds)

    @property
    def position_unit(self) -> str:
        """The unit of the joint coordinates: 'rad', 'm', or 'rad|m' for an arm with both."""
        kinds = set(self.prismatic)
        return "rad|m" if len(kinds) == 2 else ("m" if True in kinds else "rad")

    @property
    def parameters(self) -> np.ndarray:
        """Inertial parameter vector theta of :meth:`regressor`: 10 per joint body.

        Per body: mass, first moments m c (x, y, z), inertia about the joint frame
        (xx, xy, yy, xz, yz, zz), as Pinocchio orders them.
        """
        return np.concatenate([b.toDynamicParameters() for b in self.model.inertias[1:]])

    # -- a frame -------------------------------------------------------------------------
    def _frame_id(self, frame: str | None) -> int:
        if frame is None:
            return self.ee_frame_id
        fid = self._frame_ids.get(frame)
        if fid is None:  # looked up once: frame functions sit in controllers' hot loops
            if not self.model.existFrame(frame):
                raise ReplearnError(f"{self.name}: no frame named '{frame}'.")
            fid = self._frame_ids[frame] = _find_frame(self.model, frame)
        return fid

    def frame_position(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """World position of a frame (the end effector by default), m."""
        fid = self._frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, self.configuration(q))
        return self.data.oMf[fid].translation.copy()

    def frame_rotation(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """World orientation of a frame as a 3x3 rotation matrix."""
        fid = self._frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, self.configuration(q))
        return self.data.oMf[fid].rotation.copy()

    def frame_jacobian(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """Jacobian (6, dof) of a frame, linear rows first, in world-aligned axes at the frame."""
        fid = self._frame_id(frame)
        J = pin.computeFrameJacobian(
            self.model, self.data, self.configuration(q), fid, pin.LOCAL_WORLD_ALIGNED
        )
        # Pinocchio hands a one-column matrix back as a vector (one-dof robots): keep it 2-D.
        return np.array(J).reshape(6, self.dof)

    def frame_drift(self, q: np.ndarray, v: np.ndarray, frame: str | None = None) -> np.ndarray:
        """Drift J'(q, q') q' (6,) of a frame: its classical acceleration when q'' = 0.

        Linear part in m/s^2, angular in rad/s^2, world-aligned axes, so that the frame's
        acceleration is ``J q'' + J' q'``.
        """
        fid = self._frame_id(frame)
        pin.forwardKinematics(self.model, self.data, self.configuration(q), v, np.zeros(self.dof))
        acc = pin.getFrameClassicalAcceleration(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)
        return acc.vector.copy()

    # -- other models of the same robot ---------------------------------------------------
    def copy_with(self, model: pin.Model, name: str) -> Robot:
        """A Robot like this one (frame, limits, reference) around another Pinocchio model."""
        return Robot(
            model,
            name,
            source=self.source,
            ee_frame=self.ee_frame,
            reference=self.reference,
            package_dirs=self.package_dirs,
            locked=self.locked,
            auto_locked=self.auto_locked,
        )

    def with_payload(self, mass: float, radius: float = 0.03) -> Robot:
        """A copy carrying a solid sphere of ``mass`` kg at the end-effector frame.

        A negative mass removes such a sphere (used to vary a payload: removing what was
        added gives back the robot exactly); the body it is taken from must keep a positive
        mass and a physical inertia.

        Raises:
            ReplearnError: the mass is not finite, or removing it leaves an impossible body.
        """
        if not np.isfinite(mass):
            raise ReplearnError(
                f"{self.name}: the payload must be a finite mass in kg; got {mass}."
            )
        if mass == 0.0:
            return self.copy_with(pin.Model(self.model), self.name)
        model = pin.Model(self.model)
        frame = model.frames[self.ee_frame_id]
        # pin.Inertia refuses a negative inertia, so a load is removed by subtraction (exact:
        # the inertial parameters are linear in the bodies).
        sphere = frame.placement.act(pin.Inertia.FromSphere(abs(mass), radius))
        joint = frame.parentJoint
        body = model.inertias[joint] + sphere if mass > 0 else model.inertias[joint] - sphere
        moments = np.linalg.eigvalsh(body.inertia) if body.mass > 0 else np.array([-1.0])
        if body.mass <= 0.0 or moments[0] < -1e-12 * max(float(moments[-1]), 1e-12):
            raise ReplearnError(
                f"{self.name}: removing {-mass:g} kg at '{self.ee_frame}' leaves its body with "
                f"no mass or an impossible inertia (it has {model.inertias[joint].mass:g} kg); "
                "use a smaller payload change."
            )
        model.inertias[joint] = body
        return self.copy_with(model, f"{self.name}+{mass:g}kg")

    def with_bodies_scaled(self, factors: Sequence[float], name: str | None = None) -> Robot:
        """A copy whose body i has its mass and inertia times ``factors[i]`` (> 0).

        The centre of mass of each body stays where it is, so any positive factor gives a
        physical body.
        """
        if len(factors) != self.model.njoints - 1 or min(factors) <= 0:
            raise ReplearnError(
                f"{self.name}: need one factor > 0 per body ({self.model.njoints - 1}); "
                f"got {list(factors)}."
            )
        model = pin.Model(self.model)
        for i, f in enumerate(factors, start=1):
            inertia = model.inertias[i]
            model.inertias[i] = pin.Inertia(
                inertia.mass * f, inertia.lever.copy(), inertia.inertia * f
            )
        return self.copy_with(model, name or self.name)

    def with_parameters(
        self, theta: np.ndarray, name: str | None = None, armature: np.ndarray | None = None
    ) -> Robot:
        """A copy whose bodies have the inertial parameters ``theta`` (:attr:`parameters`'s layout).

        ``armature``: the rotor inertia reflected to each joint, kg m^2 (Pinocchio's
        ``model.armature``, added to M's diagonal), in place of this robot's; None keeps it.
        Not checked for physical consistency: a fitted vector may leave a body with a
        negative mass or moment, which Pinocchio's algorithms still take (as long as M is
        positive definite along the motion).
        """
        theta = np.asarray(theta, float)
        bodies = self.model.njoints - 1
        if theta.shape != (10 * bodies,):
            raise ReplearnError(
                f"{self.name}: need 10 inertial parameters per body ({10 * bodies}); got "
                f"{theta.shape}."
            )
        model = pin.Model(self.model)
        for j in range(1, bodies + 1):
            model.inertias[j] = pin.Inertia.FromDynamicParameters(theta[10 * (j - 1) : 10 * j])
        if armature is not None:
            given = np.asarray(armature, float)
            if given.shape != (self.model.nv,):
                raise ReplearnError(
                    f"{self.name}: need one armature per degree of freedom ({self.model.nv}); "
                    f"got {given.shape}."
                )
            model.armature = given.copy()
        return self.copy_with(model, name or f"{self.name} (fitted)")

    def nominal(self, model_error: float = 0.0, payload: float = 0.0) -> Robot:
        """The model a controller believes in: masses and inertias off by up to ``model_error``.

        Body i's mass and inertia (about its centre of mass, which stays where it is) are
        scaled by ``1 + model_error * s_i`` with a fixed pattern ``s_i`` of alternating sign
        and varying size in [0.5, 1], so the same call always gives the same model and the
        errors do not cancel into a plain scale. ``payload`` (kg) is then added at the end
        effector (:meth:`with_payload`).

        Args:
            model_error: relative size of the error, in [0, 1).
            payload: extra mass at the end effector, kg.
        """
        if not 0.0 <= model_error < 1.0:
            raise ReplearnError(
                f"model_error must be in [0, 1) (a fraction, 0.2 for 20 %); got {model_error}."
            )
        factors = [
            1.0 + model_error * model_error_pattern(i) for i in range(self.model.njoints - 1)
        ]
        label = f"{self.name} (nominal, error {model_error:g})" if model_error else self.name
        robot = self.with_bodies_scaled(factors, label)
        return robot.with_payload(payload) if payload else robot


def model_error_pattern(i: int) -> float:
    """The sign and size (in [-1, -0.5] or [0.5, 1]) of the model error of body ``i``."""
    golden = 0.6180339887498949
    size = 1.0 - 0.5 * ((i * golden) % 1.0)
    return size if i % 2 == 0 else -size


def _find_frame(model: pin.Model, name: str) -> int:
    """Index of the frame ``name``; a body's frame where a joint or a fixed joint shares it.

    (model.getFrameId refuses a name that several frames have, so100's "gripper".)
    """
    order = (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT)
    matches = [k for k, f in enumerate(model.frames) if f.name == name]
    rank = {
        k: order.index(model.frames[k].type) if model.frames[k].type in order else 3
        for k in matches
    }
    return min(matches, key=lambda k: (rank[k], k))


def _default_frame(model: pin.Model) -> str:
    """The end effector: a frame named like one, else the last body frame of the last joint."""
    last_joint = model.njoints - 1
    candidates = [f for f in model.frames if f.parentJoint == last_joint]
    for hint in _FRAME_HINTS:
        for frame in reversed(candidates):
            if hint in frame.name.lower():
                return frame.name
    bodies = [f for f in candidates if f.type == pin.FrameType.BODY]
    return (bodies or candidates)[-1].name


def _limits(model: pin.Model, continuous: list[tuple[int, int]]) -> Limits:
    """Limits per degree of freedom; Pinocchio's placeholder values become +-inf."""
    lower = np.full(model.nv, -np.inf)
    upper = np.full(model.nv, np.inf)
    cont_v = {jv for _, jv in continuous}
    for j in model.joints[1:]:
        if j.idx_v in cont_v:
            continue
        lo = model.lowerPositionLimit[j.idx_q : j.idx_q + j.nq]
        hi = model.upperPositionLimit[j.idx_q : j.idx_q + j.nq]
        # lower >= upper (e.g. both 0, as in example-robot-data's double pendulum) is a
        # placeholder for "no limit": a joint with that range could not move at all.
        empty = lo >= hi
        lower[j.idx_v : j.idx_v + j.nv] = np.where((np.abs(lo) > 1e10) | empty, -np.inf, lo)
        upper[j.idx_v : j.idx_v + j.nv] = np.where((np.abs(hi) > 1e10) | empty, np.inf, hi)
    velocity = np.where(
        (model.velocityLimit <= 0) | (model.velocityLimit > 1e10), np.inf, model.velocityLimit
    )
    effort = np.where(
        (model.effortLimit <= 0) | (model.effortLimit > 1e10), np.inf, model.effortLimit
    )
    return Limits(lower, upper, velocity.copy(), effort.copy())


def _middle_of_limits(limits: Limits) -> np.ndarray:
    bounded = np.isfinite(limits.lower) & np.isfinite(limits.upper)
    middle = 0.5 * (np.where(bounded, limits.lower, 0.0) + np.where(bounded, limits.upper, 0.0))
    return middle


def rigid_terms(
    robots: Sequence[Robot], q: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robot b's M(q_b), C(q_b, v_b) and g(q_b) for each row b of q, v (B, dof).

    (B, dof, dof), (B, dof, dof), (B, dof): the bytes of :meth:`Robot.mass_matrix`,
    :meth:`Robot.coriolis_matrix` and :meth:`Robot.gravity` (the same Pinocchio calls in the
    same order, the upper triangle of M mirrored for all rows at once).
    """
    B, n = len(robots), robots[0].dof
    raw, C, g = np.empty((B, n, n)), np.empty((B, n, n)), np.empty((B, n))
    for b, robot in enumerate(robots):
        model, data, cfg = robot.model, robot.data, robot.configuration(q[b])
        raw[b] = pin.crba(model, data, cfg)
        C[b] = pin.computeCoriolisMatrix(model, data, cfg, v[b])
        g[b] = pin.computeGeneralizedGravity(model, data, cfg)
    rows, cols = _upper_of(n)
    M = np.empty((B, n, n))  # C-ordered, as each of Robot.mass_matrix's is
    np.add(raw[:, rows, cols], 0.0, out=M)  # Robot.mass_matrix's mirror
    return M, C, g


@functools.cache
def _upper_of(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays that read an (n, n) symmetric matrix from its upper triangle."""
    i, j = np.indices((n, n))
    return np.minimum(i, j), np.maximum(i, j)
