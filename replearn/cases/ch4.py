"""Case study 4.4: the two-operational-modes controller against its one-mode relatives.

The thesis's setup (section 4.4): a planar two-link arm with equal link lengths, m1 = 2.5 kg,
m2 = 2 kg, following q1 = sin(pi t), q2 = cos(pi t); figs. 4.1-4.6 show the 1st and the 10th
operation, whose position and velocity errors shrink. What it leaves out, and our choice:

- link length: 0.5 m (the shipped arm ``two_link_ch4``);
- the controller's model ("estimates"): every body's mass and inertia off by up to 20 %,
  ``robot.nominal(0.2)``;
- trial length: one period of the motion, 2 s, at dt = 1 ms; 10 trials (the figures' 10th
  operation); each trial starts on the desired motion;
- gains: the two-mode controller's defaults (:class:`replearn.controllers.two_mode.TwoMode`).

The three controllers, on the same plant, motion, model and feedback gains:

- ``two-mode``: (4.24)-(4.27), S_hat_0 from the nominal model;
- ``two-mode-single``: the same law with no memory across trials (single operational mode);
- ``pd-feedforward``: the pure learning law (repetitive operational mode only), the survey's
  PD plus learned feedforward (2.16)-(2.20) started from zero. Chosen because it is the
  survey law with the same structure as the two-mode law: a feedback acting within the
  trial and a feedforward learned from it across trials. With the PD equal to the two-mode
  feedback (kp_PD = (kp + K_L) lambda, kd_PD = kp + K_L) and beta = K_L / (kp + K_L), its
  update H_{k+1} = H_k + beta T_k equals the two-mode update S_hat_k = S_hat_{k-1} - K_L r_k,
  so the two differ only in what the thesis says they should: the model-based start and the
  nonlinear within-trial terms of the single operational mode.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from replearn.cases.base import CaseResult, Claim, as_printed, ratio
from replearn.controllers.base import Task
from replearn.controllers.two_mode import TwoMode
from replearn.model.loading import load_robot
from replearn.model.robot import Robot
from replearn.runs.api import run
from replearn.runs.history import History
from replearn.runs.loop import Progress
from replearn.scenarios import make_setup

#: the thesis's arm, with our link length (0.5 m).
ROBOT = "two_link_ch4"
#: the relative error of the controller's model (the thesis's "estimates"; our choice).
MODEL_ERROR = 0.2
#: the thesis's figures compare the 1st and the 10th operation.
TRIALS = 10
#: the issue's bar: the two-mode error of trial 10 at most this fraction of trial 1's.
CONVERGED_FRACTION = 0.05

TWO_MODE, SINGLE_MODE, PURE_LEARNING = "two-mode", "two-mode-single", "pd-feedforward"


def comparison_gains(robot: str | Robot = ROBOT) -> dict[str, dict[str, Any]]:
    """The gains of the three controllers, equal feedback for all (see the module docstring).

    Returns:
        controller name -> its options for :func:`replearn.run`.
    """
    true = load_robot(robot) if isinstance(robot, str) else robot
    trajectory = make_setup(true).trajectory
    law = TwoMode()
    law.reset(Task(trajectory, true.nominal(MODEL_ERROR)))
    gains = {"kp": law.kp, "kl": law.kl, "lam": law.lam, "beta": law.beta}
    two_mode = {k: v.tolist() for k, v in gains.items()}
    feedback = law.kp + law.kl
    pure = {
        "kp": (feedback * law.lam).tolist(),
        "kd": feedback.tolist(),
        "beta": float(np.mean(law.kl / feedback)),
        "start": "zero",
    }
    # The laws as printed: without the Q-filter our defaults add for long runs.
    return {
        TWO_MODE: as_printed(TWO_MODE, two_mode),
        SINGLE_MODE: as_printed(SINGLE_MODE, two_mode),
        PURE_LEARNING: as_printed(PURE_LEARNING, pure),
    }


def reproduce(
    robot: str | None = None, trials: int | None = None, progress: Progress | None = None
) -> CaseResult:
    """Run the two-mode controller and its two one-mode relatives and check the claims.

    Args:
        robot: the true robot (default the thesis's arm ``two_link_ch4`` on the ch. 4
            motion; any other robot follows its default motion).
        trials: number of trials (default 10).
        progress: called after each trial of each run with (trial, trials, figures).

    Returns:
        The three runs (by controller name) and the claims, measured.
    """
    name = robot or ROBOT
    n = TRIALS if trials is None else trials
    true = load_robot(name)
    runs: dict[str, History] = {}
    for controller, gains in comparison_gains(true).items():
        runs[controller] = run(
            true,
            controller=controller,
            trials=n,
            model_error=MODEL_ERROR,
            gains=gains,
            supervise=False,  # the laws as printed
            progress=progress,
        )
    result = CaseResult("ch4", runs, claims(runs))
    result.notes.extend(
        [
            f"true robot {name}; the controllers' model is robot.nominal({MODEL_ERROR}) "
            "(the thesis's 'estimates' are not given); "
            f"motion '{runs[TWO_MODE].resolved.trajectory}' over {runs[TWO_MODE].duration:g} s.",
            "pure learning law: pd-feedforward (2.16)-(2.20) from zero, with the two-mode "
            "feedback as its PD and beta = K_L / (kp + K_L), so it learns at the same rate.",
            "two-mode-single restarts from the nominal model every trial: without noise its "
            "every trial is the two-mode controller's first.",
        ]
    )
    return result


def claims(runs: dict[str, History]) -> list[Claim]:
    """The thesis's and the issue's claims on the three runs, each beside its measurement."""
    two, single, pure = runs[TWO_MODE], runs[SINGLE_MODE], runs[PURE_LEARNING]
    last = len(two)
    e_two, e_single, e_pure = (h.series("rms_error") for h in (two, single, pure))
    out = []
    for key, what, fig in (
        ("rms_error", "position", "figs. 4.1-4.5"),
        ("rms_velocity_error", "velocity", "figs. 4.3-4.4, 4.6"),
    ):
        s = two.series(key)
        out.append(
            Claim(
                f"({fig}) two-mode: the {what} error shrinks from the 1st to the "
                f"{_nth(last)} operation (RMS, rad{'' if what == 'position' else '/s'})",
                {"trial 1": s[0], f"trial {last}": s[-1], "ratio": s[-1] / s[0]},
                bool(s[-1] < s[0]),
            )
        )
    r = ratio(two)
    out.append(
        Claim(
            f"two-mode: RMS error of trial {last} <= {CONVERGED_FRACTION:.0%} of trial 1's",
            r,
            bool(r <= CONVERGED_FRACTION),
        )
    )
    out.append(
        Claim(
            "(ch. 3) trial 1: two-mode beats the pure learning law (repetitive mode only)",
            {TWO_MODE: e_two[0], PURE_LEARNING: e_pure[0], "ratio": e_two[0] / e_pure[0]},
            bool(e_two[0] < e_pure[0]),
        )
    )
    out.append(
        Claim(
            f"(ch. 3) trial {last}: two-mode beats the single-mode controller",
            {
                TWO_MODE: e_two[-1],
                SINGLE_MODE: e_single[-1],
                "ratio": e_two[-1] / e_single[-1],
            },
            bool(e_two[-1] < e_single[-1]),
        )
    )
    return out


def _nth(k: int) -> str:
    suffix = "th" if 10 <= k % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(k % 10, "th")
    return f"{k}{suffix}"
