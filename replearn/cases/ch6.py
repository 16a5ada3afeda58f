"""Case study 6.4: the adaptive law for flexible joints, and its estimates carried across trials.

The thesis's setup (section 6.4, (6.46)-(6.47) and its table): one link on a flexible joint,
``I q1'' + MgL sin q1 + K (q1 - q2) = 0``, ``J q2'' - K (q1 - q2) = u``, true I = 0.031 kg m^2,
J = 0.004 kg m^2, MgL = 0.8 N m, K = 50 N m/rad; the controller starts from I = 0.025,
J = 0.005, MgL = 0.6, K = 60; gains Gamma1 = [2 20], Gamma2 = 0.04, Gamma3 = 10000, delta = 80
samples, alpha = 10, Kd = 5, lambda1 = 2.5, lambda2 = 1.5, dt = 1 ms; q_d = 1.25 t^3 -
0.9375 t^4 + 0.1875 t^5 over 2.5 s. Figs. 6.1-6.8: link position and velocity, motor errors,
and the four estimates over time; the text says the link tracks with high precision while
the motor keeps relatively large errors.

Our readings and choices:

- Angles. The thesis's gravity term MgL sin q1 measures q1 from the hanging position; the
  shipped link ``one_link_ch6`` measures angles from the horizontal (gravity MgL cos q). We
  shift the desired motion by -pi/2, which only moves the angle origin: the dynamics are
  (6.46) exactly and the link swings up from hanging down.
- Motion. (6.47) is the quintic that goes from rest at 0 to rest at 1 rad in 2 s
  (q(2) = 1, q'(2) = q''(2) = 0); run on to 2.5 s it climbs again (q'(2.5) = 1.46 rad/s). We
  read "in the time interval of 2.5 seconds" as the 2 s move held at 1 rad to 2.5 s.
- Parameters. theta1 = (I, MgL) of the thesis are Pinocchio's joint1.Izz (inertia about the
  joint) and joint1.mcx (first moment, MgL = g mcx), the two the controller estimates
  (``parameters="joint1.Izz,joint1.mcx"``); Gamma1 = [2 20] on (I, MgL) is [2, 20/g^2] on
  (Izz, mcx). The nominal link is a uniform rod with I = 0.025 and MgL = 0.6.
- Across trials (the issue's two-mode idea, not the thesis's): ``carry_estimates=True``, so
  trial k + 1 starts from trial k's final estimates; trial 1 is the thesis's single run.

Beside it, on the same link: the non-singular law with everything known (Theorem 6.1), the
singular first law (6.13)-(6.14), and the adaptive law started from the true values. And two
multi-joint arms with the adaptive law at its default gains, estimates carried over, initial
K and J off by the table's ratios (K~ = 1.2 K, J~ = 1.25 J), link model off by 20 %:

- ``two_link_ch10`` (ch. 10's arm, K = 1000 N m/rad as the thesis's ch. 10; J = 0.1 kg m^2
  is our choice, a small geared motor) on the ch. 10 motion, model ``two_link_ch10_nominal``;
- the Panda with harmonic-drive joints (our choice): K = 1e4 N m/rad on joints 1-4 and
  5e3 on 5-7, reflected motor inertia J = 0.3 kg m^2 on 1-4 and 0.1 on 5-7, on its default
  motion. Its highest joint mode is 905 rad/s, within reach of RK4 at 1 ms.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from replearn.cases.base import CaseResult, Claim
from replearn.controllers.base import Controller
from replearn.controllers.flexible_adaptive import EstimatesRecord, FlexibleAdaptive, estimates_of
from replearn.controllers.flexible_nonsingular import FlexibleNonsingular
from replearn.controllers.flexible_singular import FlexibleSingular
from replearn.model.loading import load_robot
from replearn.model.planar_arm import planar_arm
from replearn.model.robot import Robot
from replearn.motion.trajectory import Trajectory, time_grid
from replearn.plants.flexible import FlexibleJoints, FlexiblePlant
from replearn.runs.history import History
from replearn.runs.loop import Progress, learn
from replearn.runs.simulate import DivergenceError
from replearn.scenarios import trajectory_for
from replearn.scenarios.flexible import default_motor_inertia

#: gravity of Pinocchio's models, m/s^2 (MgL = G mcx).
G = 9.81
#: the thesis's table: true values and the controller's initial estimates.
TRUE = {"I": 0.031, "MgL": 0.8, "J": 0.004, "K": 50.0}
ESTIMATE = {"I": 0.025, "MgL": 0.6, "J": 0.005, "K": 60.0}
#: the thesis's gains (Gamma1 on (I, MgL); delta = 80 samples of 1 ms).
GAMMA1_THESIS = (2.0, 20.0)
THESIS_GAINS: dict[str, Any] = {
    "kd": 5.0,
    "lambda1": 2.5,
    "lambda2": 1.5,
    "alpha": 10.0,
    "delta": 0.08,
    "gamma2": 0.04,
    "gamma3": 1e4,
}
LINK = "one_link_ch6"
#: trials with the estimates carried over (the thesis has one run; our choice).
TRIALS = 5
#: "high precision": the link's worst error at most this fraction of the motion (1 rad)
#: and of its peak speed (our bar for the thesis's words).
PRECISION = 0.01
#: "bounded": every estimate stays within this factor of its true value, and positive.
BOUND_FACTOR = 10.0
#: K~ / K and J~ / J of the thesis's table, used for the other arms too.
K_RATIO, J_RATIO = ESTIMATE["K"] / TRUE["K"], ESTIMATE["J"] / TRUE["J"]
#: the link model error of the multi-joint arms (our choice, as in ch. 4).
MODEL_ERROR = 0.2

TWO_LINK, TWO_LINK_K, TWO_LINK_J = "two_link_ch10", 1000.0, 0.1
PANDA_K = (1e4, 1e4, 1e4, 1e4, 5e3, 5e3, 5e3)
PANDA_J = (0.3, 0.3, 0.3, 0.3, 0.1, 0.1, 0.1)
#: for --robot: each joint's mode with its link held still at this frequency (our choice).
MODE_HZ = 15.0

ADAPTIVE, KNOWN, SINGULAR, TRUE_START, DEFLECTED = (
    "one_link adaptive",
    "one_link known (6.29)",
    "one_link singular (6.13)",
    "one_link adaptive, true start",
    "one_link adaptive, deflected motor target",
)


def ch6_motion(dt: float = 1e-3) -> Trajectory:
    """(6.47) from rest at 0 to rest at 1 rad in 2 s, held to 2.5 s, shifted by -pi/2.

    The shift puts the thesis's q1 = 0 (hanging, MgL sin q1) at our -pi/2 (angles from the
    horizontal, MgL cos q).
    """
    t = time_grid(2.5, dt)
    s = np.minimum(t, 2.0)
    q = 1.25 * s**3 - 0.9375 * s**4 + 0.1875 * s**5
    v = 3.75 * s**2 - 3.75 * s**3 + 0.9375 * s**4
    a = 7.5 * s - 11.25 * s**2 + 3.75 * s**3
    return Trajectory(t, q[:, None] - np.pi / 2, v[:, None], a[:, None], "ch6 (6.47), held")


def one_link(inertia: float, load: float, name: str) -> Robot:
    """A uniform rod on a joint: inertia I about the joint (kg m^2) and load MgL (N m)."""
    length = 3.0 * G * inertia / (2.0 * load)  # I = m l^2 / 3, MgL = m g l / 2
    return planar_arm([2.0 * load / (G * length)], [length], name)


def joints_for(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """K and J for an arm the case does not know (``--robot``), our choice.

    J: :func:`replearn.plants.flexible.default_motor_inertia`; K: each joint's spring against
    its link inertia at the reference posture rings at :data:`MODE_HZ`.
    """
    diag = np.diag(robot.mass_matrix(robot.reference))
    return diag * (2 * np.pi * MODE_HZ) ** 2, default_motor_inertia(robot)


def reproduce(
    robot: str | None = None, trials: int | None = None, progress: Progress | None = None
) -> CaseResult:
    """Run the ch. 6 link, the flexible two-link arm and the flexible Panda; check the claims.

    Args:
        robot: run only this robot with flexible joints (K, J from :func:`joints_for`)
            instead of the thesis's link and the two arms.
        trials: trials with the estimates carried over (default 5).
        progress: called after each trial of each run with (trial, trials, figures).

    Returns:
        The runs by name and the claims, measured.
    """
    n = TRIALS if trials is None else trials
    if robot is not None:
        true = load_robot(robot)
        K, J = joints_for(true)
        runs = {f"{true.name} adaptive": _arm_run(true, K, J, None, n, progress)}
        result = CaseResult("ch6", runs, _arm_claims(runs))
        result.notes.append(
            f"{true.name}: K = {np.round(K, 1).tolist()} N m/rad (joint modes at {MODE_HZ:g} Hz "
            f"with the link held), J = {np.round(J, 4).tolist()} kg m^2 (our choice); initial "
            f"estimates K~ = {K_RATIO:g} K, J~ = {J_RATIO:g} J, link model off by "
            f"{MODEL_ERROR:.0%}."
        )
        return result
    runs = link_runs(n, progress)
    two = load_robot(TWO_LINK)
    runs[f"{TWO_LINK} adaptive"] = _arm_run(
        two, TWO_LINK_K, TWO_LINK_J, load_robot(f"{TWO_LINK}_nominal"), n, progress
    )
    runs["panda adaptive"] = _arm_run(
        load_robot("panda"), np.array(PANDA_K), np.array(PANDA_J), None, n, progress
    )
    result = CaseResult("ch6", runs, link_claims(runs) + _arm_claims(runs))
    result.notes.extend(
        [
            "the thesis's q1 (from hanging, MgL sin q1) is our q + pi/2 (from the horizontal, "
            "MgL cos q): the motion is shifted by -pi/2 and the dynamics are (6.46) exactly.",
            "(6.47) reaches rest at 1 rad at t = 2 s; we hold it there to 2.5 s.",
            f"two_link_ch10: K = {TWO_LINK_K:g} N m/rad (ch. 10), J = {TWO_LINK_J:g} kg m^2 "
            "(ours), model two_link_ch10_nominal (m2 = 3.0 kg, ch. 10); panda: K = "
            f"{list(PANDA_K)} N m/rad, J = {list(PANDA_J)} kg m^2 (ours), model "
            f"panda.nominal({MODEL_ERROR}); both start from K~ = {K_RATIO:g} K, "
            f"J~ = {J_RATIO:g} J (the table's ratios) at the adaptive law's default gains.",
        ]
    )
    return result


def link_runs(trials: int = TRIALS, progress: Progress | None = None) -> dict[str, History]:
    """The thesis's link under the ch. 6 laws.

    The adaptive law with the estimates carried over ``trials`` trials; for one trial each,
    the known-parameter law (6.29), the singular law (6.13) (left out if it diverges) and
    the adaptive law started from the true values.
    """
    true = load_robot(LINK)
    plant = FlexiblePlant(true, TRUE["K"], TRUE["J"])
    motion = ch6_motion()
    nominal = one_link(ESTIMATE["I"], ESTIMATE["MgL"], f"{LINK}_nominal")
    estimated = FlexibleJoints(np.array([ESTIMATE["K"]]), np.array([ESTIMATE["J"]]))
    exact = FlexibleJoints(np.array([TRUE["K"]]), np.array([TRUE["J"]]))
    runs = {
        ADAPTIVE: _run(plant, thesis_adaptive(True), motion, nominal, estimated, trials, progress),
        DEFLECTED: _run(
            plant, thesis_adaptive(True, "deflected"), motion, nominal, estimated, trials, progress
        ),
        KNOWN: _run(plant, FlexibleNonsingular(**_known_gains()), motion, true, exact, 1, progress),
        TRUE_START: _run(plant, thesis_adaptive(False), motion, true, exact, 1, progress),
    }
    try:
        runs[SINGULAR] = _run(
            plant, FlexibleSingular(kd=THESIS_GAINS["kd"]), motion, true, exact, 1, progress
        )
    except DivergenceError:
        pass
    for h in runs.values():
        _summarise(h, link=True)
    return runs


def thesis_adaptive(carry: bool, motor_reference: str = "link") -> FlexibleAdaptive:
    """The adaptive law with the thesis's gains, estimating (I, MgL) as (Izz, mcx).

    ``motor_reference`` 'deflected' is our fix of the motor loop's target
    (:class:`replearn.controllers.flexible_adaptive.FlexibleAdaptive`).
    """
    return FlexibleAdaptive(
        **THESIS_GAINS,
        gamma1=[GAMMA1_THESIS[0], GAMMA1_THESIS[1] / G**2],
        parameters="joint1.Izz,joint1.mcx",
        carry_estimates=carry,
        motor_reference=motor_reference,
    )


def _known_gains() -> dict[str, Any]:
    return {k: THESIS_GAINS[k] for k in ("kd", "lambda1", "lambda2", "alpha", "delta")}


def _run(
    plant: FlexiblePlant,
    controller: Controller,
    motion: Trajectory,
    model: Robot,
    known: FlexibleJoints,
    trials: int,
    progress: Progress | None,
) -> History:
    """``controller`` on the flexible plant, told ``known`` of its joints."""
    history = learn(
        plant,
        controller,
        motion,
        model,
        knowledge=known,
        trials=trials,
        progress=progress,
        supervise=False,  # the laws as printed
        keep="all",
    )
    history.annotations.update(
        {
            "stiffness": plant.stiffness.tolist(),
            "motor_inertia": plant.motor_inertia.tolist(),
            "initial_estimates": {
                "stiffness": known.stiffness.tolist(),
                "motor_inertia": known.motor_inertia.tolist(),
            },
        }
    )
    return history


def _arm_run(
    true: Robot,
    K: float | np.ndarray,
    J: float | np.ndarray,
    model: Robot | None,
    trials: int,
    progress: Progress | None,
) -> History:
    plant = FlexiblePlant(true, K, J)
    motion = trajectory_for(true, "auto", None, 1e-3)
    model = true.nominal(MODEL_ERROR) if model is None else model
    known = FlexibleJoints(K_RATIO * plant.stiffness, J_RATIO * plant.motor_inertia)
    # the thesis's motor target (q_d), as for the link; the law's default is 'deflected'
    law = FlexibleAdaptive(carry_estimates=True, motor_reference="link")
    history = _run(plant, law, motion, model, known, trials, progress)
    _summarise(history, link=False)
    return history


def _summarise(history: History, link: bool) -> None:
    """Motor errors per trial, and the thesis's four estimates on the link, into the summary."""
    for trial, summary in zip(history.trials, history.summaries, strict=True):
        s = summary.figures
        e2 = trial.motor_q - trial.desired.q
        e2v = trial.motor_v - trial.desired.v
        s["max_motor_error"] = float(np.abs(e2).max())
        s["max_motor_velocity_error"] = float(np.abs(e2v).max())
        s["max_velocity_error"] = float(np.abs(trial.velocity_error).max())
        if link and isinstance(trial.record, EstimatesRecord):
            for name, series in link_estimates(trial).items():
                s[f"estimate_{name}"] = float(series[-1])


def link_estimates(trial: Any) -> dict[str, np.ndarray]:
    """I, MgL, J, K of the one-link run over the trial (figs. 6.5-6.8), from its estimates."""
    est = estimates_of(trial)
    names = est.names
    return {
        "I": est.theta1[:, names.index("joint1.Izz")],
        "MgL": G * est.theta1[:, names.index("joint1.mcx")],
        "J": est.J[:, 0],
        "K": est.K[:, 0],
    }


def link_claims(runs: dict[str, History]) -> list[Claim]:
    """The thesis's statements on its link run (trial 1) and the laws beside it."""
    first = runs[ADAPTIVE][0]
    motion = first.desired
    span = float(np.ptp(motion.q))
    peak = float(np.abs(motion.v).max())
    e, ev = np.abs(first.error).max(), np.abs(first.velocity_error).max()
    e2 = np.abs(first.motor_q - motion.q).max()
    e2v = np.abs(first.motor_v - motion.v).max()
    out = [
        Claim(
            "(6.4, figs. 6.1-6.2) the link's position and velocity track with high precision "
            f"(worst errors <= {PRECISION:.0%} of the {span:.2g} rad move and of its "
            f"{peak:.3g} rad/s peak speed)",
            {"max |e| rad": float(e), "max |e'| rad/s": float(ev)},
            bool(e <= PRECISION * span and ev <= PRECISION * peak),
        ),
        Claim(
            "(6.4, figs. 6.3-6.4) the motor keeps relatively large tracking errors: larger "
            "than the link's",
            {
                "max |theta - q_d| rad": float(e2),
                "max |theta' - q_d'| rad/s": float(e2v),
                "motor / link, position": float(e2 / e),
                "motor / link, velocity": float(e2v / ev),
            },
            bool(e2 > e and e2v > ev),
        ),
    ]
    est = link_estimates(first)
    ranges = {k: (float(v.min()), float(v.max())) for k, v in est.items()}
    bounded = all(
        TRUE[k] / BOUND_FACTOR <= lo and hi <= BOUND_FACTOR * TRUE[k]
        for k, (lo, hi) in ranges.items()
    )
    out.append(
        Claim(
            "(figs. 6.5-6.8) the estimates of I, MgL, J and K stay bounded over the run (within "
            f"a factor {BOUND_FACTOR:g} of the true values {TRUE})",
            {f"{k} [min, max], end": [lo, hi, float(est[k][-1])] for k, (lo, hi) in ranges.items()},
            bounded,
        )
    )
    known = runs[KNOWN][0]
    ek = np.abs(known.error[:, 0])
    out.append(
        Claim(
            "(Theorem 6.1) with K, J and the link known, the non-singular law (6.29) makes the "
            "link converge: error at the end of the 0.5 s hold below 10 % of its worst",
            {"max |e| rad": float(ek.max()), "|e(2.5 s)| rad": float(ek[-1])},
            bool(ek[-1] < 0.1 * ek.max()),
        )
    )
    true_start = runs[TRUE_START][0].metrics()["rms_error"]
    thesis_start = first.metrics()["rms_error"]
    out.append(
        Claim(
            "(6.3) adaptation makes up for wrong initial estimates: starting from the true "
            "values does no worse than from the table's estimates (RMS link error, rad)",
            {"table's estimates": thesis_start, "true values": true_start},
            bool(true_start <= thesis_start),
        )
    )
    if SINGULAR in runs:
        sing = runs[SINGULAR][0]
        measured: Any = {
            "saturated steps": int(sing.saturated_steps),
            "of": int(sing.u.shape[0]),
            "RMS e rad": sing.metrics()["rms_error"],
            "RMS e rad, (6.29)": known.metrics()["rms_error"],
        }
        fails = sing.saturated_steps > 0.1 * sing.u.shape[0] or (
            sing.metrics()["rms_error"] > 10 * known.metrics()["rms_error"]
        )
    else:
        measured, fails = "the trial diverged", True
    out.append(
        Claim(
            "(6.2, Case 1) the first law (6.13)-(6.14) breaks down near r2 = 0: it saturates "
            "over 10 % of the trial or tracks 10 times worse than (6.29)",
            measured,
            bool(fails),
        )
    )
    out.append(_carry_claim("the ch. 6 link", runs[ADAPTIVE]))
    out.append(
        _carry_claim(
            "the ch. 6 link with the motor loop tracking q_d + K^-1 Y1 theta1 (ours)",
            runs[DEFLECTED],
        )
    )
    return out


def _arm_claims(runs: dict[str, History]) -> list[Claim]:
    out = []
    for name, h in runs.items():
        if name.startswith("one_link"):
            continue
        out.append(_carry_claim(name.replace(" adaptive", ""), h))
        K0 = np.array(h.annotations["initial_estimates"]["stiffness"]) / K_RATIO
        J0 = np.array(h.annotations["initial_estimates"]["motor_inertia"]) / J_RATIO
        lo = hi = 1.0
        for trial in h:
            est = estimates_of(trial)
            for series, true in ((est.K, K0), (est.J, J0)):
                lo = min(lo, float((series / true).min()))
                hi = max(hi, float((series / true).max()))
        out.append(
            Claim(
                f"{name.replace(' adaptive', '')}: the estimates of K and J stay bounded over "
                f"all trials (within a factor {BOUND_FACTOR:g} of the true values)",
                {"min estimate / true": lo, "max estimate / true": hi},
                bool(1 / BOUND_FACTOR <= lo and hi <= BOUND_FACTOR),
            )
        )
    return out


def _carry_claim(what: str, history: History) -> Claim:
    e = history.series("rms_error")
    falls = len(e) > 1 and e[-1] < e[0]
    monotone = all(b < a for a, b in zip(e, e[1:], strict=False))
    return Claim(
        f"(issue) with the estimates carried over, the error falls across trials on {what} "
        f"(RMS link error of trial {len(e)} below trial 1's)",
        {
            "RMS e per trial, rad": [float(x) for x in e],
            f"trial {len(e)} / trial 1": float(e[-1] / e[0]),
            "falls every trial": bool(monotone),
            "RMS e' per trial, rad/s": [float(x) for x in history.series("rms_velocity_error")],
            "saturated steps per trial": [int(x) for x in history.series("saturated_steps")],
        },
        bool(falls),
    )
