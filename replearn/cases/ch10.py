"""Case study 10.4: neural learning control of a two-link arm with flexible joints.

The thesis's setup (section 10.4): a two-link arm with equal links, m1 = 2.0 kg, m2 = 2.5 kg
(``two_link_ch10``, l = 0.6 m our choice as ch. 8's), joint stiffness K = 1000 N m/rad, the
controller's model m2 = 3.0 kg (``two_link_ch10_nominal``), the motion (10.9) over 2 s, the
teacher (10.2)-(10.3), then an 8-20-40-2 network (link q, link q', motor q', desired q'')
beside a PD (fig. 10.1); figs. 10.6-10.7 show the results after 2 and 8 learning steps and
fig. 10.8 the error falling over the learning steps.

What the thesis leaves out, and our choice:

- the motor inertia J: 0.1 kg m^2 on both joints (a small geared motor; the same choice as
  the ch. 6 case for this arm), known to the controller with K (the datasheet's values,
  ``Task.plant``);
- dt = 1 ms; every trial starts on the desired motion, motors included (the ILC reset
  x_k(0) = x_d(0)): (10.9) starts with q_d''(0) = (6, 9) rad/s^2, so the motors start turned
  ahead by K^-1 (M q_d''(0) + g) (:class:`replearn.plants.flexible.FlexiblePlant`). Started
  with the springs bent only for gravity (``start="rest"``, the run ``thesis, rest start``),
  the link cannot take that acceleration at once and part of the first tenth of a second's
  error is there in every trial;
- the gains and the training effort: the controller's defaults
  (:class:`replearn.controllers.neural_flexible.NeuralFlexible`);
- trial numbering: our trial 1 is the teacher's (fig. 10.3); after 2 and 8 learning steps are
  our trials 3 and 9; 9 trials in all.

Runs (``neural-flexible`` in each): ``thesis``; ``thesis, rest start``, the same with
the springs bent at the start for gravity only; ``J=...``, the same
with lighter and heavier motors (0.02-0.3 kg m^2); ``panda``, the Panda with harmonic-drive
joints (as the ch. 6 case: K = 1e4 N m/rad on joints 1-4 and 5e3 on 5-7, J = 0.3 and
0.1 kg m^2) on its default motion, its model off by 20 % (``robot.nominal(0.2)``). With
``robot`` another robot takes the thesis arm's place (K = 1000, J = 0.1 on a planar
two-link arm, the Panda's joints on any other; the model ``nominal(0.2)``).

Why the error does not fall further (see
:mod:`replearn.controllers.neural_flexible`) the learning acts like "next feedforward = this
command", which can only shrink the error where the closed loop's sensitivity is below 1;
with a spring between motor and link it exceeds 1 in a band (3.8-7.8 Hz on this arm with
J = 0.1) that the training filter must cut, and what is cut is not learnt. The lighter the
motor, the higher that band and the better it works.
"""

from __future__ import annotations

import numpy as np

from replearn.cases.base import CaseResult, Claim, is_thesis_arm, ratio, true_and_model
from replearn.model.loading import load_robot
from replearn.model.robot import Robot
from replearn.motion.trajectory import thesis_trajectory
from replearn.plants.flexible import FlexiblePlant
from replearn.runs.history import History
from replearn.runs.loop import Progress, learn
from replearn.scenarios import trajectory_for

ROBOT, MODEL = "two_link_ch10", "two_link_ch10_nominal"
#: the thesis's K (N m/rad) and our J (kg m^2).
STIFFNESS, MOTOR_INERTIA = 1000.0, 0.1
#: the motor inertias of the sweep, kg m^2.
INERTIA_SWEEP = (0.02, 0.05, 0.1, 0.3)
#: the Panda's joints (as the ch. 6 case): K (N m/rad) and J (kg m^2) per joint.
PANDA_STIFFNESS = (1e4, 1e4, 1e4, 1e4, 5e3, 5e3, 5e3)
PANDA_INERTIA = (0.3, 0.3, 0.3, 0.3, 0.1, 0.1, 0.1)
DURATION, DT = 2.0, 1e-3
#: the teacher and 8 learning trials (fig. 10.7: "after eight learning steps").
TRIALS = 9
#: the issue's bar: the RMS link error after 8 learning trials at most this fraction of the
#: teacher trial's.
CONVERGED_FRACTION = 0.10


def flexible_plant(
    robot: Robot, motor_inertia: float | None = None, start: str = "desired"
) -> FlexiblePlant:
    """The case's flexible joints on ``robot``, starting as ``start`` says (FlexiblePlant).

    The thesis's K with our J (or ``motor_inertia``) on a planar two-link arm, the Panda's
    harmonic drives on any other robot of 7 joints, else K = 1e4 N m/rad, J = 0.3 kg m^2.
    """
    if is_thesis_arm(robot):
        J = MOTOR_INERTIA if motor_inertia is None else motor_inertia
        return FlexiblePlant(robot, STIFFNESS, J, start=start)
    if robot.dof == len(PANDA_STIFFNESS):
        return FlexiblePlant(robot, PANDA_STIFFNESS, PANDA_INERTIA, start=start)
    return FlexiblePlant(robot, 1e4, 0.3, start=start)


def run_case(
    plant: FlexiblePlant, model: Robot, trials: int, progress: Progress | None = None
) -> History:
    """``neural-flexible`` on a flexible plant.

    The motion is ch. 10's on a thesis arm, else the robot's default motion.
    """
    from replearn.controllers.neural_flexible import NeuralFlexible

    robot = plant.robot
    traj = (
        thesis_trajectory("ch10", DURATION, DT)
        if is_thesis_arm(robot)
        else trajectory_for(robot, "default", DURATION, DT)
    )
    return learn(
        plant,
        NeuralFlexible(),
        traj,
        model,
        trials=trials,
        progress=progress,
        supervise=False,  # the law as printed
        keep="all",  # the case's figures show trials of the run's middle
    )


def reproduce(
    robot: str | None = None, trials: int | None = None, progress: Progress | None = None
) -> CaseResult:
    """The thesis case, the motor-inertia sweep and the flexible Panda; the claims, measured.

    Args:
        robot: the true robot in place of the thesis arm (its model: ``nominal(0.2)``).
        trials: trials per run (default 9: the teacher's and 8 learning trials).
        progress: called after each trial of each run with (trial, trials, figures).
    """
    n = TRIALS if trials is None else trials
    true, model = true_and_model(robot, ROBOT, MODEL)
    runs: dict[str, History] = {"thesis": run_case(flexible_plant(true), model, n, progress)}
    if is_thesis_arm(true):
        rest = flexible_plant(true, start="rest")
        runs["thesis, rest start"] = run_case(rest, model, n, progress)
        for J in INERTIA_SWEEP:
            if J != MOTOR_INERTIA:
                runs[f"J={J:g}"] = run_case(flexible_plant(true, J), model, n, progress)
    if robot is None:
        panda = load_robot("panda")
        runs["panda"] = run_case(flexible_plant(panda), panda.nominal(0.2), n, progress)
    result = CaseResult("ch10", runs, claims(runs))
    plant = flexible_plant(true)
    result.notes.extend(
        [
            f"true robot {true.name}, model {model.name}; K = "
            f"{np.round(plant.stiffness, 1).tolist()} N m/rad, J = "
            f"{np.round(plant.motor_inertia, 3).tolist()} kg m^2 (J our choice); motion "
            f"'{runs['thesis'].resolved.trajectory}' over {runs['thesis'].duration:g} s at "
            f"dt = {runs['thesis'].dt:g} s.",
            "trial 1 is the teacher's ((10.2)-(10.3)); after 2 and 8 learning steps "
            "(figs. 10.6-10.7) are our trials 3 and 9.",
            f"fastest joint mode of the main run's plant: {plant.fastest_frequency():.0f} rad/s.",
            _best_note(runs["thesis"]),
        ]
    )
    return result


def _best_note(history: History) -> str:
    """Where the error was smallest, as a fraction of the teacher trial's."""
    e = history.series("rms_error")
    k = int(np.argmin(e))
    return (
        f"the smallest RMS link error is trial {k + 1}'s ({k} learning steps), "
        f"{e[k] / e[0]:.1%} of the teacher's; the last trial's is {e[-1] / e[0]:.1%}."
    )


def _after(series: list[float], steps: int) -> float | None:
    return series[steps] if steps < len(series) else None


def claims(runs: dict[str, History]) -> list[Claim]:
    """The thesis's and the issue's claims, each beside its measurement."""
    main = runs["thesis"]
    e = main.series("rms_error")
    last = len(e) - 1
    shown = {"teacher": e[0]}
    for k in (2, 8):
        if _after(e, k) is not None:
            shown[f"after {k} learning steps"] = e[k]
    if last not in (2, 8):
        shown[f"after {last} learning steps"] = e[-1]
    out = [
        Claim(
            "(figs. 10.6-10.8) the link error falls from the teacher trial over the learning "
            "steps (RMS, rad)",
            shown,
            bool(len(e) > 1 and max(e[1:]) < e[0]),
        )
    ]
    r = ratio(main)
    out.append(
        Claim(
            f"(issue) RMS link error after {last} learning trials <= "
            f"{CONVERGED_FRACTION:.0%} of the teacher trial's",
            r,
            bool(r <= CONVERGED_FRACTION),
        )
    )
    sweep = {MOTOR_INERTIA: r} | {
        float(name.split("=")[1]): ratio(h) for name, h in runs.items() if name.startswith("J=")
    }
    if len(sweep) > 1:
        sweep = dict(sorted(sweep.items()))
        values = list(sweep.values())
        out.append(
            Claim(
                "(ours) the lighter the motor (the faster the joint mode), the smaller the "
                "error left: last / teacher RMS error per J (kg m^2)",
                {f"J={k:g}": round(v, 3) for k, v in sweep.items()},
                bool(all(a < b for a, b in zip(values, values[1:], strict=False))),
            )
        )
    if "thesis, rest start" in runs:
        rs = ratio(runs["thesis, rest start"])
        out.append(
            Claim(
                "(ours) the ILC reset matters: started with the springs bent only for gravity "
                "(the link at rest, not at q_d''(0)), the RMS error of the last trial / the "
                "teacher's is larger",
                {"reset on the desired motion": r, "rest start": rs},
                bool(rs > r),
            )
        )
    if "panda" in runs:
        rp = ratio(runs["panda"])
        out.append(
            Claim(
                f"(issue) the Panda with flexible joints: RMS error of the last trial <= "
                f"{CONVERGED_FRACTION:.0%} of the teacher trial's",
                rp,
                bool(rp <= CONVERGED_FRACTION),
            )
        )
    return out
