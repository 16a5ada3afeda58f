"""The survey laws of chapter 2, side by side on one robot: the baselines of every new law.

The thesis surveys these laws without a case study of its own; the bar is the issue's: with
the controller's model off by 20 % (``robot.nominal(0.2)``), each law's RMS position error
of trial 10 is at most 10 % of trial 1's. On the thesis arm ``two_link_ch8`` (the default)
the motion is the ch. 8 one; any other robot follows its default motion. Every law runs
with its default gains (scaled by the inertia each joint sees), so this is also the check
that the defaults need no tuning; the Q-filter that some laws have on by default for long
runs is off (:func:`replearn.cases.base.as_printed`): the laws as printed.
"""

from __future__ import annotations

from replearn.cases.base import CaseResult, Claim, as_printed, ratio
from replearn.runs.api import run
from replearn.runs.loop import Progress

#: the laws of sections 2.2-2.6, by their ``--controller`` names.
SURVEY_LAWS = (
    "arimoto-p",
    "arimoto-d",
    "arimoto-pd",
    "high-gain",
    "pd-feedforward",
    "discrete-time",
    "newton",
    "sadegh",
)
ROBOT = "two_link_ch8"
MODEL_ERROR = 0.2
TRIALS = 10
#: the issue's bar: trial 10's RMS error at most this fraction of trial 1's.
BAR = 0.10


#: options whose default changed since this case was measured, as it was measured (the D
#: gain: 1 then, 0.8 now for a margin over a 0.5x-2x inertia band; docs/readings.md).
MEASURED_WITH: dict[str, dict[str, float]] = {
    "arimoto-d": {"gamma": 1.0},
    "arimoto-pd": {"gamma": 1.0},
}


def reproduce(
    robot: str | None = None, trials: int | None = None, progress: Progress | None = None
) -> CaseResult:
    """Run every survey law on ``robot`` and check that each learns to the bar.

    Args:
        robot: the true robot (default ``two_link_ch8`` on the ch. 8 motion).
        trials: number of trials (default 10).
        progress: called after each trial of each run with (trial, trials, figures).

    Returns:
        One run per law and one claim per law, measured.
    """
    name = robot or ROBOT
    n = TRIALS if trials is None else trials
    runs = {
        law: run(
            name,
            controller=law,
            trials=n,
            model_error=MODEL_ERROR,
            supervise=False,  # the laws as printed
            gains=as_printed(law, MEASURED_WITH.get(law)),
            progress=progress,
        )
        for law in SURVEY_LAWS
    }
    claims = [
        Claim(
            f"{law}: RMS position error of trial {n} <= {BAR:.0%} of trial 1's "
            f"(model error {MODEL_ERROR})",
            {
                "trial 1 (rad)": history.series("rms_error")[0],
                f"trial {n} (rad)": history.series("rms_error")[-1],
                "ratio": ratio(history),
            },
            ratio(history) <= BAR,
        )
        for law, history in runs.items()
    ]
    result = CaseResult("ch2", runs, claims)
    result.notes.append(
        f"true robot {name}, motion '{runs[SURVEY_LAWS[0]].resolved.trajectory}', the laws' "
        f"model robot.nominal({MODEL_ERROR}), default gains. The first-generation laws "
        "(arimoto-*, discrete-time, newton) learn on the velocity output with a current-trial "
        "PD on by default; --gain feedback=off gives the open-loop law as printed."
    )
    return result
