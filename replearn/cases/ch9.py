"""Case study 9.4: neural learning control of the force on a compliant wall.

The thesis's setup (section 9.4, table 9.1): a two-link arm, true m1 = 2 kg, m2 = 2.5 kg,
l = 0.6 m (``two_link_ch8``), the controller's model m1 = 1.7, m2 = 2.0, l = 0.6
(``two_link_ch9_nominal``); a wall F_e = K_e (x - X_e) for x > X_e (9.20); the arm moves
from A to B along y while pressing 10 N along x; the teacher is task-space inverse dynamics
(9.16) on the model, then a 7-25-35-2 network (q, q', desired q'', force) beside PD position
and P force feedback (fig. 9.2). Figs. 9.11-9.13 show the contact force of trials 1, 2 and
7; section 9.5 says the method failed when the environment was very stiff.

What the thesis leaves out, and our choice:

- the wall: X_e = 0.7 m, K_e = 1e4 N/m (a stiff rubber pad: 10 N presses it 1 mm), no
  damping. The arm's plane is world x-z, so the arm's x is world x and its y is world z;
- A = (0.7, -0.2) m and B = (0.7, 0.2) m in the arm's (x, y), pressed 1 mm into the wall
  (where 10 N is at rest), elbow up; a rest-to-rest quintic from A to B in 2 s at
  dt = 1 ms. The arm starts at A already pressing 10 N, so the contact phase is the whole
  trial and the force figures are over every sample;
- the gains and the training effort: the controllers' defaults
  (:class:`replearn.controllers.neural_force.NeuralForce`);
- trial numbering: our trial 1 is the teacher's (the thesis's fig. 9.5), so the thesis's
  trials 1, 2 and 7 are our trials 2, 3 and 8; 8 trials in all.

Runs (``neural-force`` in each): ``thesis`` (K_e = 1e4); the stiffness sweep ``K_e=...``
from 1e3 to 3e6 N/m; ``kf=1 K_e=...``, the force gain held at 1 instead of the default
rule (:func:`replearn.controllers.task_space_teacher.force_gain`), on walls 3 times softer
and stiffer than where that loop is predicted to lose its damping (:func:`bounce_stiffness`);
and ``panda``, the Panda pressing 10 N on a table 10 cm under its hand's reference
position (K_e = 1e4), moving along it, its model off by 20 % (``robot.nominal(0.2)``). With
``robot`` another robot takes the thesis arm's place (on a table if it is not a planar
two-link arm).

Where the method stops working, and why (what the runs measure). The force on a wall is
held by the torque along its normal (the wall takes up any position error); per trial, a
force error is corrected by the P force loop's share of the command, kf times the error.
Sampled at dt and held over the step, that loop acts dt/2 late, which on a wall of stiffness
K_e adds -kf K_e dt / 2 of damping. Held at kf = 1 it bounces off a stiff wall (contact lost,
force error ~ 10 N); lowered to keep the loop damped (kf ~ 1 / K_e), the correction per trial
shrinks with it and the learning stalls.
"""

from __future__ import annotations

import numpy as np

from replearn.cases.base import CaseResult, Claim, is_thesis_arm, ratio, true_and_model
from replearn.model.ik import solve_pose
from replearn.model.loading import load_robot
from replearn.model.robot import Robot
from replearn.motion.reference import Reference
from replearn.motion.trajectory import rest_to_rest
from replearn.plants.contact import ContactPlant, Wall
from replearn.runs.history import History
from replearn.runs.loop import Progress, learn
from replearn.scenarios import Setup
from replearn.scenarios.wall import check_step, path_trajectory, wall_setup

ROBOT, MODEL = "two_link_ch8", "two_link_ch9_nominal"
#: the wall's plane X_e (m) and stiffness K_e (N/m): our choice.
WALL_X, STIFFNESS = 0.7, 1e4
#: A and B in the arm's (x, y) = world (x, z), m: our choice.
A, B = (0.7, -0.2), (0.7, 0.2)
#: the thesis's 10 N.
FORCE = 10.0
DURATION, DT = 2.0, 1e-3
#: the teacher and 7 learning trials (the thesis's trials 1..7 are ours 2..8).
TRIALS = 8
#: the stiffness sweep, N/m.
SWEEP = (1e3, 1e4, 1e5, 3e5, 1e6, 3e6)
#: the walls of the sweep with the force gain held at 1, as multiples of the predicted
#: stiffness where the sampled force loop loses its damping (:func:`bounce_stiffness`).
FIXED_GAIN_SWEEP = (1 / 3, 3.0)
#: the method works at a K_e if the last trial's mean force error is at most this fraction
#: of the teacher trial's (our bar: the learning removes at least half of the error).
WORKS = 0.5
#: the table under the hand of a robot that is not a planar arm, m below its reference.
TABLE_DROP = 0.1
#: the elbow-up start of the thesis arm (IK guess), rad.
_ELBOW_UP = (1.0, -1.9)

FORCE_KEY = "mean_abs_force_error"


class ForceCaseResult(CaseResult):
    """A case whose report shows the mean force error per trial, N."""

    def report(self, key: str = FORCE_KEY) -> str:
        """The runs' mean |f - f_d| per trial side by side, then the claims."""
        return super().report(key)


def thesis_setup(robot: Robot | None = None, stiffness: float = STIFFNESS, dt: float = DT) -> Setup:
    """The thesis's wall, A-B motion and 10 N on a planar two-link arm (default ch. 8's).

    The frame ('tip') starts at A pressed F / K_e into the wall x = X_e and moves to B at
    the same depth, rest to rest over :data:`DURATION`.
    """
    robot = robot or load_robot(ROBOT)
    wall = Wall(np.array([WALL_X, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), stiffness)
    depth = wall.depth_for(FORCE) * wall.normal
    a = np.array([A[0], 0.0, A[1]]) + depth
    b = np.array([B[0], 0.0, B[1]]) + depth
    q0 = solve_pose(robot, "tip", a, np.array(_ELBOW_UP))

    def path(t: np.ndarray) -> np.ndarray:
        return a + np.outer(rest_to_rest(t, DURATION), b - a)

    traj = path_trajectory(robot, "tip", q0, path, DURATION, dt, "ch9 A-B")
    plant = ContactPlant(robot, wall, "tip")
    check_step(plant, q0, dt)
    return Setup(plant, Reference(traj, np.full((traj.t.size, 1), FORCE), plant.force_axes))


def table_setup(robot: Robot, stiffness: float = STIFFNESS, dt: float = DT) -> Setup:
    """A table :data:`TABLE_DROP` under the hand's reference position, pressed with 10 N."""
    z = robot.frame_position(robot.reference)[2] - TABLE_DROP
    return wall_setup(robot, f"z<{z:.4f}:k={stiffness:g}", force=FORCE, duration=DURATION, dt=dt)


def case_setup(robot: Robot, stiffness: float) -> Setup:
    """The thesis's wall for a planar two-link arm, a table for any other robot."""
    return thesis_setup(robot, stiffness) if is_thesis_arm(robot) else table_setup(robot, stiffness)


def run_case(
    setup: Setup,
    model: Robot,
    trials: int,
    gains: dict[str, float] | None = None,
    progress: Progress | None = None,
) -> History:
    """``neural-force`` (with ``gains``) on a contact setup."""
    from replearn.controllers.neural_force import NeuralForce

    return learn(
        setup.plant,
        NeuralForce(None, **(gains or {})),
        setup.reference,
        model,
        trials=trials,
        progress=progress,
        supervise=False,  # the law as printed
        keep="all",  # the case's figures show trials of the run's middle
    )


def reproduce(
    robot: str | None = None, trials: int | None = None, progress: Progress | None = None
) -> CaseResult:
    """The thesis case, the stiffness sweeps and the Panda on a table; the claims, measured.

    Args:
        robot: the true robot in place of the thesis arm (its model: ``nominal(0.2)``).
        trials: trials per run (default 8: the teacher's and 7 learning trials).
        progress: called after each trial of each run with (trial, trials, figures).
    """
    n = TRIALS if trials is None else trials
    true, model = true_and_model(robot, ROBOT, MODEL)
    runs: dict[str, History] = {}
    for k in SWEEP:
        name = "thesis" if k == STIFFNESS else f"K_e={k:g}"
        runs[name] = run_case(case_setup(true, k), model, n, progress=progress)
    predicted = bounce_stiffness(case_setup(true, STIFFNESS), model)
    for factor in FIXED_GAIN_SWEEP:
        k = float(f"{factor * predicted:.2g}")
        runs[f"kf=1 K_e={k:g}"] = run_case(
            case_setup(true, k), model, n, {"kf": 1.0, "teacher_kf": 1.0}, progress
        )
    if robot is None:
        panda = load_robot("panda")
        runs["panda"] = run_case(table_setup(panda), panda.nominal(0.2), n, progress=progress)
    result = ForceCaseResult("ch9", runs, claims(runs, predicted))
    main = runs["thesis"]
    result.notes.extend(
        [
            f"true robot {true.name}, model {model.name}; "
            + (
                f"wall x = {WALL_X} m (world x), A = {A}, B = {B} m in the arm's (x, y) = "
                "world (x, z)"
                if is_thesis_arm(true)
                else f"table {TABLE_DROP} m under the hand's reference position"
            )
            + f"; K_e = {STIFFNESS:g} N/m; {FORCE:g} N pressed all along (contact phase = "
            f"whole trial); {main.duration:g} s at dt = {main.dt:g} s.",
            "trial 1 is the teacher's (task-space inverse dynamics (9.16) with force feedback); "
            "the thesis's trials 1, 2, 7 (figs. 9.11-9.13) are our trials 2, 3, 8.",
            f"the method 'works' at a K_e when the last trial's mean |f - f_d| is <= {WORKS:g} "
            "of the teacher trial's (our bar).",
        ]
    )
    return result


def _thesis_trials(series: list[float]) -> dict[str, float]:
    """The teacher and the thesis's trials 1, 2 and 7 (ours 1, 2, 3, 8) that exist."""
    out = {"teacher": series[0]}
    for thesis_k in (1, 2, 7):
        if thesis_k < len(series):
            out[f"trial {thesis_k}"] = series[thesis_k]
    return out


def bounce_stiffness(setup: Setup, model: Robot) -> float:
    """K_e (N/m) above which the teacher's force loop at kf = 1 loses its damping.

    The position loop damps the frame's motion along the normal with c = m_n kv (N s/m,
    m_n the mass the frame feels along the normal, kv the teacher's velocity gain); the
    force loop held over dt takes kf K_e dt / 2 of it away
    (:func:`replearn.controllers.task_space_teacher.force_gain`): at kf = 1 nothing is left
    from K_e = 2 c / dt.
    """
    from replearn.controllers.base import Task
    from replearn.controllers.neural import DEFAULT_BANDWIDTH
    from replearn.controllers.task_space_teacher import TaskSpaceTeacher
    from replearn.plants.contact import ContactPlant, normal_mass

    teacher = TaskSpaceTeacher(bandwidth=DEFAULT_BANDWIDTH)
    teacher.reset(Task(setup.reference, model, setup.plant.spec))
    assert isinstance(setup.plant, ContactPlant)
    wall = setup.plant.wall
    m = normal_mass(model, teacher.frame, setup.trajectory.q[0], wall.normal)
    return 2.0 * m * teacher.kv / setup.trajectory.dt


def claims(runs: dict[str, History], predicted: float | None = None) -> list[Claim]:
    """The thesis's and the issue's claims, each beside its measurement.

    Args:
        runs: the case's runs by name.
        predicted: :func:`bounce_stiffness` of the main robot (N/m), for the fixed-gain claim.
    """
    main = runs["thesis"]
    f = main.series(FORCE_KEY)
    shown = _thesis_trials(f)
    values = list(shown.values())
    out = [
        Claim(
            "(figs. 9.11-9.13) the contact force approaches 10 N: mean |f - 10 N| (N) falls "
            "from the teacher trial to the thesis's trials 1, 2 and 7",
            shown,
            bool(len(values) > 1 and all(a > b for a, b in zip(values, values[1:], strict=False))),
        ),
        Claim(
            "(issue) mean |f - 10 N| falls in every trial (N, trial 1 = teacher)",
            [round(x, 4) for x in f],
            bool(len(f) > 1 and all(a > b for a, b in zip(f, f[1:], strict=False))),
        ),
    ]
    sweep = {}
    for name, h in runs.items():
        if name == "thesis" or name.startswith("K_e="):
            k = STIFFNESS if name == "thesis" else float(name.split("=")[1])
            sweep[k] = ratio(h, FORCE_KEY)
    sweep = dict(sorted(sweep.items()))
    failing = [k for k, r in sweep.items() if not r <= WORKS]
    working = [k for k, r in sweep.items() if r <= WORKS]
    boundary = min(failing) if failing else None
    out.append(
        Claim(
            "(9.5) a very stiff environment breaks the method: last / teacher mean force "
            f"error per K_e (N/m); it works where <= {WORKS:g}",
            {
                **{f"K_e={k:g}": round(r, 3) for k, r in sweep.items()},
                "fails from K_e": boundary,
            },
            bool(working and boundary is not None and boundary > min(working)),
        )
    )
    fixed = {name: h for name, h in runs.items() if name.startswith("kf=1 K_e=")}
    if fixed:
        lost = {name: round(max(h.series("max_abs_force_error")), 2) for name, h in fixed.items()}
        stiffest = max(fixed, key=lambda s: float(s.split("=")[-1]))
        softest = min(fixed, key=lambda s: float(s.split("=")[-1]))
        measured: dict[str, float] = {}
        if predicted is not None:
            measured["predicted K_e"] = float(f"{predicted:.3g}")
        measured.update(lost)
        out.append(
            Claim(
                "(ours) with the force gain held at 1 the sampled force loop keeps contact on a "
                "wall softer than predicted (2 c / dt) and bounces off one stiffer: largest "
                f"|f - f_d| over the trials (N; {FORCE:g} = contact lost)",
                measured,
                bool(lost[stiffest] >= FORCE * 0.99 and lost[softest] < FORCE * 0.5),
            )
        )
    if "panda" in runs:
        r = ratio(runs["panda"], FORCE_KEY)
        out.append(
            Claim(
                "(issue) on the Panda's table the mean force error falls too: last / teacher",
                r,
                bool(r <= WORKS),
            )
        )
    return out
