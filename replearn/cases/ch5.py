"""Case study 5.4: motion and force learning on a constraint, and two cases of our own.

The thesis's setup (section 5.4): a two-link arm whose tip must follow a circle centred on
the axis of joint 1 and press 10 N on the work piece; the constraint fixes q2 = q2* (5.65)
and T = I (5.67); gains kp = [10 5], Lambda1 = [10 5], Lambda2 = [0.5 0.5]; "estimated
parameters" in the first trial; after 10 trials the force, velocity and position errors are
"only about 10 %" of the first trial's (figs. 5.1-5.6), and the average force error falls
from trial to trial (fig. 5.7).

What it leaves out, and our choices:

- the arm: masses and L are not given; ``two_link_ch5`` is the ch. 8 arm (2, 2.5 kg, 0.6 m);
- the circle: radius L sqrt(2) = 0.849 m, so q2* = pi/2 (the posture where the constraint is
  best conditioned, |d phi/d q2| largest); the work piece is a ring around the arm, which
  presses outward on it (the thesis's arm plane is the world x-z plane here: arm x = world
  x, arm y = world z);
- the motion: q1 = -pi/4 + (pi/4)(1 - cos(pi t)) over 2 s, the tip sweeping 90 degrees of
  the circle up and back, at rest at both ends; dt = 1 ms; 10 trials, each starting on the
  motion (the ILC reset);
- the model: every body's mass and inertia off by up to 20 %, ``robot.nominal(0.2)``;
- K_L (not given; Theorem 5.2 asks for it "sufficiently large"): the controller's default
  per-body scaling with ``learning`` = ``THESIS_LEARNING`` = 10 (the learning feedback of
  each body about 10 times K_D of its joint; the controller's default is 2).

Two cases of ours, with the controller's default gains:

- ``offset-circle``: the same arm on a circle of radius 0.35 m centred at (0.6, 0, 0.3) m,
  away from joint 1, so that both joints move (q1 between -65 and -4 degrees, the elbow
  between 63 and 120); the tip sweeps 120 degrees of the circle's rim (from -90 to 30
  degrees about its centre, elbow up) and back over 2 s, pressing 10 N on it from outside;
- ``panda-table``: ``replearn run panda --controller constrained --constraint plane:z=0.30
  --force 10``: the Panda's hand presses 10 N on a table 0.30 m above its base while
  tracing a circle on it (:func:`replearn.scenarios.surface.surface_setup`).

Per trial, in each trial's JSON: ``mean_abs_force_error`` (N, fig. 5.7; the force read at
t_0, before any command, is left out), ``rms_surface_error`` and
``rms_surface_velocity_error`` (rad, rad/s: the free coordinates of the reduced form, i.e.
the motion along the surface, as the noise-free sensors read them), ``max_abs_phi`` (m, the
largest |phi| of the true postures over the trial's 2001 samples).
"""

from __future__ import annotations

import numpy as np

from replearn.cases.base import CaseResult, Claim
from replearn.controllers.constrained import ConstrainedLearning
from replearn.model.constraints import Circle, FrameConstraint
from replearn.model.loading import load_robot
from replearn.model.robot import Robot
from replearn.motion.reference import Reference
from replearn.motion.trajectory import Trajectory, from_functions
from replearn.plants.constrained import ConstrainedPlant
from replearn.runs.history import History
from replearn.runs.loop import Progress, learn
from replearn.scenarios import Setup
from replearn.scenarios.surface import (
    desired_force,
    force_axes,
    surface_setup,
    trajectory_along,
)

ROBOT = "two_link_ch5"
#: the relative error of the controller's model (the thesis's "estimates"; our choice).
MODEL_ERROR = 0.2
#: the thesis compares the 1st and the 10th trial.
TRIALS = 10
#: trial length, s, and sample time (our choice).
DURATION, DT = 2.0, 1e-3
#: the desired contact force, N (the thesis's).
FORCE = 10.0
#: the thesis's gains (section 5.4); "kp" is K_D of (5.33).
THESIS_GAINS = {"kd": [10.0, 5.0], "lambda1": [10.0, 5.0], "lambda2": [0.5, 0.5]}
#: K_L of the thesis case relative to the controller's default (our choice).
THESIS_LEARNING = 10.0
#: "about 10 %": a ratio trial 10 / trial 1 at most this counts as bearing the claim out.
ABOUT_10_PERCENT = 0.15
#: the issue's bound on the constraint violation, m.
PHI_BOUND = 1e-5
#: the surface of ``replearn run panda --constraint ...`` in the third case.
PANDA_TABLE = "plane:z=0.30"

THESIS, OFFSET, PANDA = "thesis-circle", "offset-circle", "panda-table"


def circle_setup(constraint: FrameConstraint, traj: Trajectory) -> Setup:
    """The constrained plant, ``traj`` and :data:`FORCE` N of a case on a circle."""
    reference = Reference(
        traj, desired_force(constraint, FORCE, traj.t.size), force_axes(constraint, traj)
    )
    return Setup(ConstrainedPlant(constraint.robot, constraint), reference)


def thesis_setup(robot: Robot, duration: float = DURATION, dt: float = DT) -> Setup:
    """Case 5.4: the tip on a circle about joint 1 (q2 = pi/2), q1 sweeping 90 degrees."""
    length = float(np.linalg.norm(robot.frame_position(np.zeros(2)))) / 2
    q2 = np.pi / 2
    radius = float(np.sqrt(2 * length**2 * (1 + np.cos(q2))))  # (5.65) solved for r
    circle = Circle(np.zeros(3), radius, sign=-1.0)  # a ring around the arm
    constraint = FrameConstraint(robot, circle)
    amp, w = np.pi / 4, 2 * np.pi / duration  # one sweep up and back over the trial
    traj = from_functions(
        lambda t: np.stack([-np.pi / 4 + amp * (1 - np.cos(w * t)), np.full_like(t, q2)], 1),
        lambda t: np.stack([amp * w * np.sin(w * t), 0 * t], 1),
        lambda t: np.stack([amp * w**2 * np.cos(w * t), 0 * t], 1),
        duration,
        dt,
        "circle-about-joint-1",
    )
    return circle_setup(constraint, traj)


def offset_setup(robot: Robot, duration: float = DURATION, dt: float = DT) -> Setup:
    """A circle away from joint 1: both joints move as the tip sweeps 150 degrees of it."""
    centre, radius = np.array([0.6, 0.0, 0.3]), 0.35
    constraint = FrameConstraint(robot, Circle(centre, radius))
    # -90 to 30 degrees about the centre, elbow up: d phi / d q2 stays >= half of |J|, so
    # q2 is the constrained joint all along (with q1 constrained it is singular at -27 deg).
    start, sweep = np.radians(-90.0), np.radians(120.0)
    w = 2 * np.pi / duration

    def path(t: np.ndarray) -> np.ndarray:
        psi = start + sweep * (1 - np.cos(w * t)) / 2
        return centre + radius * np.stack([np.cos(psi), 0 * psi, np.sin(psi)], 1)

    # Elbow up: the Gauss-Newton start from a bent posture near the first point.
    q0 = constraint.solve(np.array([-1.1, 2.1]))
    traj = trajectory_along(constraint, q0, path, duration, dt, "offset-circle-arc")
    return circle_setup(constraint, traj)


def run_case(
    setup: Setup,
    gains: dict,
    *,
    trials: int = TRIALS,
    model_error: float = MODEL_ERROR,
    progress: Progress | None = None,
) -> History:
    """10 trials of the constrained controller on a setup, the model off by ``model_error``."""
    robot = setup.plant.robot
    history = learn(
        setup.plant,
        # The thesis's law: without our force memory (force_learning) unless asked for.
        ConstrainedLearning(**{"force_learning": 0.0, **gains}),
        setup.reference,
        robot.nominal(model_error),
        trials=trials,
        progress=progress,
        supervise=False,  # the law as printed
        keep="all",
    )
    assert isinstance(setup.plant, ConstrainedPlant)
    for trial, summary in zip(history.trials, history.summaries, strict=True):
        # The constraint violation of the true postures (the controller's is of the measured).
        constraint = setup.plant.constraint
        worst = max(float(np.max(np.abs(constraint.phi(q)))) for q in trial.q)
        summary.figures["max_abs_phi"] = worst
    history.annotations.update(
        {
            "model_error": model_error,
            "surface": setup.plant.constraint.describe(),
            "force": FORCE,
            "gains": {k: v for k, v in gains.items()},
        }
    )
    return history


def reproduce(
    robot: str | None = None, trials: int | None = None, progress: Progress | None = None
) -> CaseResult:
    """Run the three cases and check the thesis's claims on each.

    Args:
        robot: the arm of the first two cases (default ``two_link_ch5``; a planar arm of two
            links moving in the world x-z plane). The third case is always the Panda.
        trials: number of trials (default 10).
        progress: called after each trial of each run with (trial, trials, figures).
    """
    n = TRIALS if trials is None else trials
    arm = load_robot(robot or ROBOT)
    if arm.dof != 2:
        raise_two_link(arm)
    runs = {
        THESIS: run_case(
            thesis_setup(arm),
            dict(THESIS_GAINS, learning=THESIS_LEARNING),
            trials=n,
            progress=progress,
        ),
        OFFSET: run_case(offset_setup(arm), {}, trials=n, progress=progress),
        PANDA: run_case(
            surface_setup(load_robot("panda"), PANDA_TABLE, force=FORCE, duration=DURATION),
            {},
            trials=n,
            progress=progress,
        ),
    }
    result = CaseResult("ch5", runs, claims(runs))
    result.notes.extend(
        [
            f"model: robot.nominal({MODEL_ERROR}) (the thesis's 'estimated parameters' are not "
            "given); 10 N pressed on the surface; 2 s trials at dt = 1 ms.",
            f"{THESIS}: {runs[THESIS].annotations['surface']}; the thesis's gains; K_L ours: "
            f"learning = {THESIS_LEARNING:g} (the controller's default is 2).",
            f"{OFFSET}: {runs[OFFSET].annotations['surface']}; default gains.",
            f"{PANDA}: replearn run panda --controller constrained --constraint {PANDA_TABLE} "
            f"--force {FORCE:g}; default gains.",
            "the force error of the first samples cannot be learned: r(0) = 0 at every trial's "
            "start, so theta_hat(0) never moves, and the force error near t = 0 is corrected "
            "only through its integral e_f (5.30)-(5.32).",
        ]
    )
    return result


def raise_two_link(arm: Robot) -> None:
    """Refuse an arm the two-link cases cannot use."""
    from replearn.errors import ReplearnError

    raise ReplearnError(
        f"reproduce ch5 --robot takes a planar two-link arm (the thesis's case); {arm.name} "
        f"has {arm.dof} joints. For another robot use replearn run {arm.name} --controller "
        "constrained --constraint plane:z=0.30 --force 10."
    )


def claims(runs: dict[str, History]) -> list[Claim]:
    """The thesis's claims on every run, each beside its measurement."""
    out = []
    for name, h in runs.items():
        last = len(h)
        figures = {
            "force": h.series("mean_abs_force_error"),
            "velocity": _summary(h, "rms_surface_velocity_error"),
            "position": _summary(h, "rms_surface_error"),
        }
        for what, s in figures.items():
            r = s[-1] / s[0] if s[0] else float("inf")
            out.append(
                Claim(
                    f"{name}: (figs. 5.1-5.6) the {what} error of trial {last} is about 10 % "
                    f"of trial 1's (ratio <= {ABOUT_10_PERCENT:g})",
                    {"trial 1": s[0], f"trial {last}": s[-1], "ratio": r},
                    bool(r <= ABOUT_10_PERCENT),
                )
            )
        force = figures["force"]
        out.append(
            Claim(
                f"{name}: (fig. 5.7) the average force error falls from trial to trial",
                {"per trial (N)": [round(f, 5) for f in force]},
                bool(all(b <= a for a, b in zip(force, force[1:], strict=False))),
            )
        )
        phi = max(_summary(h, "max_abs_phi"))
        out.append(
            Claim(
                f"{name}: the constraint holds, |phi| < {PHI_BOUND:g} m over every trial",
                phi,
                bool(phi < PHI_BOUND),
            )
        )
    return out


def _summary(history: History, key: str) -> list[float]:
    return [float(v) for v in history.series(key)]
