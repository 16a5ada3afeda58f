"""A robot's inertial parameters and joint friction identified from its log, the URDF as prior.

``replearn identify``. The measured torque is modelled as (Property 1 with the friction of
:class:`~replearn.plants.friction.FrictionPlant`)

    u = Y(q, q', q'') theta + I_a q'' + D q' + F_c tanh(q' / v_s),

theta holding 10 inertial parameters per body (:attr:`Robot.parameters`), I_a each joint's
armature (the rotors' inertia reflected through the gears, kg m^2, Pinocchio's
``model.armature``: a URDF cannot hold it, so the identified one goes to the side file), D
and F_c each joint's viscous and Coulomb friction.

Samples: each logged channel goes through a cubic smoothing spline on the log's own
(irregular) times (:func:`smooth`); q'' is the derivative of the velocity's spline. The fit
minimises

    (1/N) sum_rows ((u_model - u) / sigma_j)^2 + lambda sum_k ((p_k - p0_k) / s_k)^2

over p = (theta, I_a, D, F_c), p0 the URDF's (its armature Pinocchio's: zero from a URDF),
sigma_j each joint's residual RMS of a first pass
(weighted least squares), s_k a scale of each parameter (:func:`parameter_scales`), subject
to every body being physical, its pseudo-inertia J(theta_b) = [[tr(I)/2 1 - I, m c],
[m c^T, m]] positive semi-definite (positive mass, inertia within the triangle
inequalities: a linear matrix inequality in theta), and I_a, D, F_c >= 0. The cost is a convex
quadratic and the constraints convex: :func:`constrained_minimum` solves it by a log-barrier
interior-point method. Directions of p the log excites are set by the log; the rest stay at
the URDF's (:attr:`Identification.excited`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replearn.errors import ReplearnError
from replearn.model.robot import Robot
from replearn.plants.friction import STICTION_SPEED

#: the smoothing spline's cutoff, Hz (its gain is 1/2 there), unless one is given.
CUTOFF = 5.0
#: the fraction of the log, at its end, left out of the fit and used to judge it.
HOLDOUT = 0.2
#: lambda: the weight of the prior against the normalised torque residual.
PRIOR_WEIGHT = 1e-4
#: the smoothed samples are taken every 1 / (GRID_RATE * cutoff) s.
GRID_RATE = 10.0
#: a length that sets the scale of first and second moments, m (an arm's link).
LENGTH = 0.1
#: a parameter is excited where this share of it lies in the directions the log sets.
EXCITED_SHARE = 0.5
INERTIAL_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


@dataclass(frozen=True)
class Smoothed:
    """A log's channels smoothed and sampled on a uniform grid.

    Attributes:
        t: s (N,); q: rad, v: rad/s, a: rad/s^2, u: N m, each (N, dof).
        c: tanh(q' / v_s) taken at the log's samples and smoothed as u is (N, dof).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    c: np.ndarray

    def part(self, mask: np.ndarray) -> Smoothed:
        """The samples where ``mask`` holds."""
        return Smoothed(
            self.t[mask], self.q[mask], self.v[mask], self.a[mask], self.u[mask], self.c[mask]
        )


@dataclass(frozen=True)
class Identification:
    """What ``identify`` found and how well it and the URDF explain the held-out log.

    Attributes:
        robot: the identified robot (its bodies physical).
        prior: the robot of the URDF.
        damping: viscous friction D per joint, N m s/rad.
        friction: Coulomb friction F_c per joint, N m (smoothed over ``stiction_speed``).
        armature: I_a per joint, kg m^2 (not in the URDF written: in its side file).
        prior_damping, prior_friction, prior_armature: the URDF's.
        stiction_speed: v_s, rad/s.
        names: the parameters' names: per body ``JOINT.m``, ``.mcx``, ..., ``.Izz`` (about
            the joint frame), then ``JOINT.armature``, ``JOINT.damping``, ``JOINT.friction``.
        values, prior_values, scales: the parameters identified, the URDF's, and the scale
            s_k of each (:func:`parameter_scales`), in the order of ``names``.
        excited: per parameter, whether the log sets it (else it stays at the URDF's, unless
            keeping the bodies physical moves it: :meth:`moved_unexcited`).
        singular_values: of the normalised, scaled regressor at the fit, largest first.
        fit_rms, heldout_rms: per joint, torque RMS error of the identified model on the
            fitted part and on the held-out tail, N m (NaN: no tail).
        prior_fit_rms, prior_heldout_rms: the same for the URDF's model.
        cutoff: Hz; holdout: the fraction held out; split: the time the tail starts, s.
        samples: (fitted, held out) smoothed samples.
    """

    robot: Robot
    prior: Robot
    damping: np.ndarray
    friction: np.ndarray
    prior_damping: np.ndarray
    prior_friction: np.ndarray
    armature: np.ndarray
    prior_armature: np.ndarray
    stiction_speed: float
    names: tuple[str, ...]
    values: np.ndarray
    prior_values: np.ndarray
    scales: np.ndarray
    excited: np.ndarray
    singular_values: np.ndarray
    fit_rms: np.ndarray
    heldout_rms: np.ndarray
    prior_fit_rms: np.ndarray
    prior_heldout_rms: np.ndarray
    cutoff: float
    holdout: float
    split: float
    samples: tuple[int, int]

    def moved_unexcited(self, share: float = 0.01) -> list[str]:
        """Unexcited parameters that moved by more than ``share`` of their scale anyway.

        The log does not set them on their own; they moved with an excited combination they
        are part of (less than half of them lies in it), or to keep a body physical.
        """
        moved = np.abs(self.values - self.prior_values) > share * self.scales
        return [n for n, e, m in zip(self.names, self.excited, moved, strict=True) if m and not e]

    def record(self) -> dict:
        """A JSON-ready account of the fit (the side file beside the identified URDF)."""
        def number(x: float) -> float | None:  # no held-out tail: null, not NaN
            return float(x) if np.isfinite(x) else None

        joints = {}
        for j, name in enumerate(self.robot.joint_names):
            joints[name] = {
                "armature": float(self.armature[j]),
                "damping": float(self.damping[j]),
                "friction": float(self.friction[j]),
                "heldout_rms_identified": number(self.heldout_rms[j]),
                "heldout_rms_urdf": number(self.prior_heldout_rms[j]),
                "fit_rms_identified": float(self.fit_rms[j]),
                "fit_rms_urdf": float(self.prior_fit_rms[j]),
            }
        return {
            "friction_model": "u_f = damping * dq + friction * tanh(dq / stiction_speed)",
            "armature_model": "armature * ddq added to the joint torque (Pinocchio's "
            "model.armature, kg m^2; not in the URDF)",
            "stiction_speed": self.stiction_speed,
            "cutoff_hz": self.cutoff,
            "holdout": self.holdout,
            "heldout_from_s": self.split,
            "samples": {"fitted": self.samples[0], "heldout": self.samples[1]},
            "joints": joints,
            "excited": [n for n, e in zip(self.names, self.excited, strict=True) if e],
            "not_excited": [n for n, e in zip(self.names, self.excited, strict=True) if not e],
            "not_excited_but_moved": self.moved_unexcited(),
            "singular_values": [float(s) for s in self.singular_values],
        }


def smooth(
    t: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray | None,
    u: np.ndarray,
    cutoff: float = CUTOFF,
    stiction_speed: float = STICTION_SPEED,
    step: float | None = None,
) -> Smoothed:
    """The channels through cubic smoothing splines, on a uniform grid inside the log.

    Each channel y is fitted by the spline f minimising sum_i (y_i - f(t_i))^2 +
    lam int f''^2 dt on the log's own times (scipy's ``make_smoothing_spline``), with
    lam = 1 / (h (2 pi f_c)^4), h the mean sample spacing: for evenly spaced samples its
    gain is 1 / (1 + (f / f_c)^4), a zero-phase low-pass that halves ``cutoff``; on an
    irregular grid the same within (h_local / h)^(1/4). q' is the velocity's spline (the
    derivative of the position's where ``dq`` is None), q'' its derivative, and u goes
    through the same smoother (so that model and measurement see one filter); so does the
    Coulomb term's tanh(q'/v_s), taken at the log's samples, whose steps at reversals the
    smoother spreads over 1 / f_c as it spreads the torque's. The grid
    (every ``step`` s, by default 1 / (10 f_c)) leaves out 1 / f_c at both ends, where the
    splines lose their neighbours.

    Raises:
        ReplearnError: the cutoff is not below a quarter of the sampling rate, or the log is
            shorter than 4 / f_c.
    """
    from scipy.interpolate import make_smoothing_spline

    t = np.asarray(t, float)
    h = float(np.mean(np.diff(t)))
    if not 0.0 < cutoff < 0.25 / h:
        fix = "a lower --cutoff" if cutoff >= 0.25 / h else "a --cutoff above 0 (default 5)"
        raise ReplearnError(
            f"the cutoff {cutoff:g} Hz must be above 0 and below a quarter of the log's "
            f"sampling rate ({1.0 / h:.4g} Hz); give {fix}."
        )
    margin = 1.0 / cutoff
    if t[-1] - t[0] < 4.0 * margin:
        raise ReplearnError(
            f"the log lasts {t[-1] - t[0]:.3g} s; with --cutoff {cutoff:g} Hz it needs at least "
            f"{4.0 * margin:.3g} s."
        )
    lam = 1.0 / (h * (2.0 * np.pi * cutoff) ** 4)
    step = 1.0 / (GRID_RATE * cutoff) if step is None else step
    grid = np.arange(t[0] + margin, t[-1] - margin, step)

    def spline(y: np.ndarray):
        return make_smoothing_spline(t, np.asarray(y, float), lam=lam)

    sq = spline(q)
    sv = sq.derivative() if dq is None else spline(dq)
    sc = spline(np.tanh(sv(t) / stiction_speed))
    return Smoothed(grid, sq(grid), sv(grid), sv.derivative()(grid), spline(u)(grid), sc(grid))


def parameter_names(robot: Robot) -> tuple[str, ...]:
    """The names of p = (theta, I_a, D, F_c).

    Per joint J: ``J.m`` .. ``J.Izz``; then ``J.armature``, ``J.damping``, ``J.friction``.
    """
    names = [f"{j}.{p}" for j in robot.joint_names for p in INERTIAL_NAMES]
    names += [f"{j}.armature" for j in robot.joint_names]
    names += [f"{j}.damping" for j in robot.joint_names]
    names += [f"{j}.friction" for j in robot.joint_names]
    return tuple(names)


def parameter_scales(robot: Robot, samples: Smoothed) -> np.ndarray:
    """A scale s_k per parameter of (theta, I_a, D, F_c): what counts as a large change.

    Per body: its mass m_b (at least 1 % of the heaviest body's), m_b L for first moments
    and m_b L^2 for inertias (L = :data:`LENGTH`). Per joint: F_c's scale is 10 % of the
    joint's torque RMS, D's that over the joint's velocity RMS, I_a's that over its
    acceleration RMS.
    """
    bodies = robot.model.njoints - 1
    masses = np.array([robot.model.inertias[b].mass for b in range(1, bodies + 1)])
    mass = np.maximum(masses, 1e-2 * max(float(masses.max()), 1e-12))
    unit = np.array([1.0, LENGTH, LENGTH, LENGTH] + [LENGTH**2] * 6)
    inertial = (mass[:, None] * unit[None, :]).ravel()
    torque = np.sqrt(np.mean(samples.u**2, axis=0))
    torque = np.maximum(torque, 1e-3 * max(float(torque.max()), 1e-12))
    speed = np.maximum(np.sqrt(np.mean(samples.v**2, axis=0)), 1e-6)
    acceleration = np.maximum(np.sqrt(np.mean(samples.a**2, axis=0)), 1e-6)
    return np.concatenate(
        [inertial, 0.1 * torque / acceleration, 0.1 * torque / speed, 0.1 * torque]
    )


def pseudo_inertia(theta: np.ndarray) -> np.ndarray:
    """J = [[tr(I)/2 1 - I, h], [h^T, m]] of a body's parameters (m, h = m c, I at the origin).

    Linear in theta; J is positive semi-definite exactly where the body is physical.
    """
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = np.asarray(theta, float)
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


_BASIS = np.array([pseudo_inertia(e) for e in np.eye(10)])  # J = sum_k theta_k _BASIS[k]
#: the interior point's duality gap at the end, in units of the cost.
_GAP = 1e-8


def _barrier(p: np.ndarray, bodies: int, fixed: np.ndarray, derivatives: bool = True):
    """-sum_b log det J_b(p) - sum log p_friction (and its gradient and Hessian).

    inf (and no derivatives) where p is outside.
    """
    n, nb = p.size, 10 * bodies
    rest = p[nb:]
    if np.any(rest <= 0.0):
        return np.inf, None, None
    value = -float(np.sum(np.log(rest)))
    grad, hess = np.zeros(n), np.zeros((n, n))
    for k in range(0, nb, 10):
        J = pseudo_inertia(p[k : k + 10] - fixed[k : k + 10])
        try:
            L = np.linalg.cholesky(J)
        except np.linalg.LinAlgError:
            return np.inf, None, None
        value -= 2.0 * float(np.sum(np.log(np.diag(L))))
        if derivatives:
            G = np.linalg.solve(J, _BASIS)  # J^-1 A_k
            grad[k : k + 10] = -np.trace(G, axis1=1, axis2=2)
            hess[k : k + 10, k : k + 10] = np.einsum("kij,lji->kl", G, G)
    grad[nb:] = -1.0 / rest
    hess[nb:, nb:] = np.diag(1.0 / rest**2)
    return value, grad, hess


def _room(p: np.ndarray, step: np.ndarray, bodies: int, fixed: np.ndarray) -> float:
    """The largest a with p + a step still inside (inf: no boundary that way)."""
    nb = 10 * bodies
    room = np.inf
    for k in range(0, nb, 10):
        L = np.linalg.cholesky(pseudo_inertia(p[k : k + 10] - fixed[k : k + 10]))
        Li = np.linalg.inv(L)
        worst = np.linalg.eigvalsh(Li @ pseudo_inertia(step[k : k + 10]) @ Li.T)[0]
        if worst < 0.0:
            room = min(room, -1.0 / worst)
    down = step[nb:] < 0.0
    if np.any(down):
        room = min(room, float(np.min(-p[nb:][down] / step[nb:][down])))
    return room


def constrained_minimum(
    H: np.ndarray, best: np.ndarray, start: np.ndarray, bodies: int, fixed: np.ndarray
) -> np.ndarray:
    """argmin (p - best)^T H (p - best) / 2 with every body physical and the rest >= 0.

    The first 10 ``bodies`` entries of p are the bodies' parameters (less ``fixed``, the
    parts not fitted, they must have J >= 0), the others must be >= 0. A log-barrier
    interior-point method: Newton steps on t f(p) + barrier(p) from the strictly feasible
    ``start`` (at most 99 % of the way to the boundary, then backtracking) until the
    Newton decrement is at rounding level, t growing 20-fold until the duality gap
    (4 bodies + the rest) / t is below 1e-8.
    """
    p = start.copy()
    size = 4 * bodies + p.size - 10 * bodies
    cost = lambda x: 0.5 * float((x - best) @ H @ (x - best))  # noqa: E731
    t = size / max(cost(p), 1e-12)
    while True:
        for _ in range(200):
            value, grad, hess = _barrier(p, bodies, fixed)
            grad = t * H @ (p - best) + grad
            step = -np.linalg.solve(t * H + hess, grad)
            decrement = -float(grad @ step)
            now = t * cost(p) + value
            if decrement < 1e-10 * max(1.0, abs(now)):  # centred, to rounding
                break
            a = min(1.0, 0.99 * _room(p, step, bodies, fixed))
            while a > 1e-12:
                trial = p + a * step
                after = t * cost(trial) + _barrier(trial, bodies, fixed, False)[0]
                if after <= now - 0.25 * a * decrement:
                    p = trial
                    break
                a *= 0.5
            else:
                break  # no descent left at this t
        if size / t < _GAP:
            return p
        t *= 20.0


def _strictly_physical(theta: np.ndarray) -> np.ndarray:
    """A body's theta plus a sphere of 1 mm radius and 1e-6 of its mass at its origin.

    (Strictly inside the physical set, where the interior point starts, even for a point
    mass or a massless body.)
    """
    mass = max(float(theta[0]), 1e-3) * 1e-6
    r2 = 0.4 * 1e-6  # 2/5 r^2 of a solid sphere, r = 1 mm
    return theta + mass * np.array([1.0, 0, 0, 0, r2, 0, r2, 0, 0, r2])


def linear_model(robot: Robot, s: Smoothed) -> tuple[np.ndarray, np.ndarray]:
    """(A, b) with A p = b the model of the module, p = (theta, I_a, D, F_c), rows (sample, joint).

    A = [Y(q, q', q''), diag(q''), diag(q'), diag(c)] sample by sample, b = u.
    """
    n, N = robot.dof, s.t.size
    A = np.zeros((N * n, robot.parameters.size + 3 * n))
    A[:, : -3 * n] = np.vstack([robot.regressor(s.q[i], s.v[i], s.a[i]) for i in range(N)])
    rows = np.arange(N * n)
    A[rows, A.shape[1] - 3 * n + rows % n] = s.a.ravel()
    A[rows, A.shape[1] - 2 * n + rows % n] = s.v.ravel()
    A[rows, A.shape[1] - n + rows % n] = s.c.ravel()
    return A, s.u.ravel()


def _rms(residual: np.ndarray, dof: int) -> np.ndarray:
    return np.sqrt(np.mean(residual.reshape(-1, dof) ** 2, axis=0))


def identify_log(
    prior: Robot,
    t: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray | None,
    u: np.ndarray,
    *,
    cutoff: float = CUTOFF,
    holdout: float = HOLDOUT,
    prior_weight: float = PRIOR_WEIGHT,
    stiction_speed: float = STICTION_SPEED,
    fixed: np.ndarray | None = None,
) -> Identification:
    """Inertial parameters and joint friction of ``prior``'s robot fitted to a log.

    See the module for the model, the cost and its constraints. The last ``holdout``
    of the log's duration is left out of the fit; the torque RMS there, of the identified
    model and of the URDF's, says how well each predicts torques it was not fitted to.

    Args:
        prior: the robot as its URDF describes it (the starting point and the prior).
        t: sample times, s (N,), possibly irregular.
        q: positions, rad (N, dof).
        dq: velocities, rad/s (N, dof), or None: from q's spline.
        u: measured joint torques, N m (N, dof).
        cutoff: the smoothing splines' cutoff, Hz.
        holdout: fraction of the log held out, in [0, 0.9).
        prior_weight: lambda of the cost.
        stiction_speed: v_s of the Coulomb term, rad/s.
        fixed: per body, 10 inertial parameters of a part not fitted (the links of locked
            joints a URDF keeps: :func:`replearn.model.urdf_edit.locked_parts`); the fitted
            rest of each body is the one kept physical. None: whole bodies.

    Raises:
        ReplearnError: bad arguments, or too short a log.
    """
    if not 0.0 <= holdout < 0.9:
        raise ReplearnError(f"--holdout must be in [0, 0.9) (a fraction); got {holdout:g}.")
    if not prior_weight > 0.0:
        raise ReplearnError(f"the prior weight must be > 0; got {prior_weight:g}.")
    dof = prior.dof
    s = smooth(t, q, dq, u, cutoff, stiction_speed)
    split = float(t[0] + (1.0 - holdout) * (t[-1] - t[0]))
    head, tail = s.part(s.t < split), s.part(s.t >= split)
    theta0 = prior.parameters
    nb = theta0.size
    if head.t.size < 2 * (nb + 3 * dof) // dof:
        raise ReplearnError("the part of the log to fit is too short; log longer or hold out less.")
    A, b = linear_model(prior, head)
    joint = np.arange(b.size) % dof
    D0 = np.array(prior.model.damping, float)
    F0 = np.array(prior.model.friction, float)
    I0 = np.array(prior.model.armature, float)
    p0 = np.concatenate([theta0, I0, D0, F0])
    scale = parameter_scales(prior, head)
    fixed = np.zeros(nb) if fixed is None else np.asarray(fixed, float)
    bodies = nb // 10
    # the URDF's bodies, strictly inside the physical set, and armature, friction strictly > 0
    own = np.concatenate([_strictly_physical(theta0[k : k + 10] - fixed[k : k + 10])
                          for k in range(0, nb, 10)])  # fmt: skip
    start = np.concatenate([own + fixed, np.maximum(p0[nb:], 1e-3 * scale[nb:])])

    def fit(weight: np.ndarray) -> np.ndarray:
        """The cost's minimum over physical bodies and I_a, D, F_c >= 0, for these weights."""
        WA = weight[joint, None] * A / np.sqrt(b.size)
        # the cost is (p - p*)^T H (p - p*) + const: H and the unconstrained minimum p*
        H = WA.T @ WA + np.diag(prior_weight / scale**2)
        rhs = WA.T @ (weight[joint] * b / np.sqrt(b.size)) + (prior_weight / scale**2) * p0
        best = np.linalg.solve(H, rhs)
        inside = all(np.linalg.eigvalsh(pseudo_inertia(best[k : k + 10] - fixed[k : k + 10]))[0]
                     > 0.0 for k in range(0, nb, 10))  # fmt: skip
        if inside and np.all(best[nb:] >= 0.0):
            return best  # physical already: the constrained minimum
        return constrained_minimum(2.0 * H, best, start, bodies, fixed)

    def rms(p: np.ndarray, part: Smoothed) -> np.ndarray:
        if part.t.size == 0:
            return np.full(dof, np.nan)
        Ap, bp = linear_model(prior, part)
        return _rms(Ap @ p - bp, dof)

    def weights(sigma: np.ndarray) -> np.ndarray:
        return 1.0 / np.maximum(sigma, 1e-3 * max(float(sigma.max()), 1e-12))

    # first pass: each joint's torque relative to its size; then weighted by its residual
    sigma = rms(fit(weights(np.sqrt(np.mean(b.reshape(-1, dof) ** 2, axis=0)))), head)
    p = fit(weights(sigma))
    theta, rotors = p[:nb], p[nb : nb + dof]
    D, F = p[nb + dof : nb + 2 * dof], p[nb + 2 * dof :]
    # excitation: directions whose squared singular value beats lambda are set by the log
    WAS = (weights(sigma)[joint, None] / np.sqrt(b.size)) * A * scale[None, :]
    eig, vectors = np.linalg.eigh(WAS.T @ WAS)  # squared singular values, right vectors
    eig, vectors = np.maximum(eig[::-1], 0.0), vectors[:, ::-1]
    sv = np.sqrt(eig)
    share = np.sum(vectors[:, eig > prior_weight] ** 2, axis=1)
    return Identification(
        robot=prior.with_parameters(theta, f"{prior.name} (identified)", armature=rotors),
        prior=prior,
        armature=rotors,
        prior_armature=I0,
        damping=D,
        friction=F,
        prior_damping=D0,
        prior_friction=F0,
        stiction_speed=stiction_speed,
        names=parameter_names(prior),
        values=p,
        prior_values=p0,
        scales=scale,
        excited=share > EXCITED_SHARE,
        singular_values=sv,
        fit_rms=rms(p, head),
        heldout_rms=rms(p, tail),
        prior_fit_rms=rms(p0, head),
        prior_heldout_rms=rms(p0, tail),
        cutoff=cutoff,
        holdout=holdout,
        split=split,
        samples=(head.t.size, tail.t.size),
    )
