"""Case study 8.4: neural learning control of motion, the thesis's arm and the Panda.

The thesis's setup (section 8.4, table 8.1): a two-link arm, true m1 = 2 kg, m2 = 2.5 kg,
l = 0.6 m (``two_link_ch8``), the controller's model m1 = 1.7, m2 = 3.1, l = 0.8
(``two_link_ch8_nominal``), the motion (8.11), a 6-25-35-2 network, 9 trials; the teacher
trial is computed torque (8.8) on the model. Runs, each with the ``neural`` controller
(:class:`replearn.controllers.neural.NeuralLearning`, its defaults):

- ``thesis``: the thesis case;
- ``thesis+payload``: the same with the payload changed by up to 10 % of the last link's mass
  from trial 2 on, a new draw each trial (figs. 8.15-8.16; ``learn(payload_variation=0.1)``);
- ``thesis+noise``: the same with 5 % position and 10 % velocity measurement noise
  (figs. 8.17-8.20; :class:`replearn.runs.simulate.MeasurementNoise`);
- ``panda``, ``panda+payload``, ``panda+noise``: the same three on the Panda, on its default
  motion, the model off by 20 % (``robot.nominal(0.2)``), the network (21, 25, 35, 7).

What the thesis leaves out, and our choice: the trial length, 2 s at dt = 1 ms (the ch8
trajectory's own); the gains and training effort, the controller's defaults; the seed 0.

The measurement noise is white at 1 kHz and sized relative to the motion (5 % of the RMS of
q_d). No feedforward can remove the error the PD makes by reacting to it, so the noise runs
are also compared with a reference trial: the same PD plus the exact inverse dynamics of the
true robot along the motion, under the same noise. That is the floor of this PD.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replearn.cases.base import CaseResult, Claim
from replearn.controllers.base import Task
from replearn.controllers.neural import NeuralLearning
from replearn.controllers.pd_feedforward import PDFeedforward
from replearn.errors import ReplearnError
from replearn.model.loading import load_robot
from replearn.model.robot import Robot
from replearn.motion.trajectory import Trajectory, thesis_trajectory
from replearn.plants.rigid import RigidPlant
from replearn.runs.history import History
from replearn.runs.loop import Progress, learn
from replearn.runs.simulate import MeasurementNoise, TrialSettings, run_trial
from replearn.scenarios import trajectory_for

#: the thesis's true arm and the model the controller is given (table 8.1).
THESIS_ROBOT, THESIS_MODEL = "two_link_ch8", "two_link_ch8_nominal"
#: the second robot of the case, and its model error (our choice).
OTHER_ROBOT, MODEL_ERROR = "panda", 0.2
#: the thesis's figures go to the 9th trial.
TRIALS = 9
#: the issue's bar: the abs-sum position error of the last trial at most 1/10 of trial 1's.
FALL_FACTOR = 10.0
#: our bar for "reaches the noise floor": the last noisy trial within this factor of the
#: PD-plus-exact-inverse-dynamics reference under the same noise.
FLOOR_FACTOR = 1.5
#: the thesis's robustness runs: 10 % payload change, 5 % / 10 % measurement noise.
PAYLOAD_VARIATION = 0.1
NOISE = MeasurementNoise(position=0.05, velocity=0.10)
SEED = 0

VARIANTS = ("", "+payload", "+noise")


@dataclass
class NeuralCaseResult(CaseResult):
    """A :class:`CaseResult` whose table shows the thesis's figure, the abs-sum error."""

    def report(self, key: str = "abs_sum_error") -> str:
        """The runs' ``key`` per trial (default: sum of |e|, fig. 8.13), then the claims."""
        return super().report(key)


@dataclass(frozen=True)
class Arm:
    """One robot of the case: the true robot, the model the controller gets, the motion."""

    label: str
    true: Robot
    model: Robot
    trajectory: Trajectory


def arm(robot: str | None) -> Arm:
    """The thesis arm (``None`` or ``two_link_ch8``) or another robot on its motion.

    Raises:
        ReplearnError: if the robot cannot be loaded.
    """
    if robot is None or robot == THESIS_ROBOT:
        return Arm(
            "thesis", load_robot(THESIS_ROBOT), load_robot(THESIS_MODEL), thesis_trajectory("ch8")
        )
    true = load_robot(robot)
    traj = trajectory_for(true, "auto", None, 1e-3)
    return Arm(true.name, true, true.nominal(MODEL_ERROR), traj)


def run_variant(a: Arm, variant: str, trials: int, progress: Progress | None = None) -> History:
    """The neural controller on ``a``: plain, ``+payload`` or ``+noise``."""
    if variant not in VARIANTS:
        raise ReplearnError(f"unknown variant {variant!r}; use one of {VARIANTS}")
    history = learn(
        RigidPlant(a.true),
        NeuralLearning(),
        a.trajectory,
        a.model,
        trials=trials,
        settings=TrialSettings(noise=NOISE if variant == "+noise" else None),
        seed=SEED,
        payload_variation=PAYLOAD_VARIATION if variant == "+payload" else 0.0,
        progress=progress,
        supervise=False,  # the law as printed
        keep="all",  # the case's figures show trials of the run's middle
    )
    history.annotations.update(
        {
            "payload_variation": PAYLOAD_VARIATION if variant == "+payload" else 0.0,
            "noise": variant == "+noise",
        }
    )
    return history


def noise_floor(a: Arm, noise: MeasurementNoise = NOISE, seed: int = SEED) -> dict[str, float]:
    """One trial of the neural controller's PD plus the TRUE inverse dynamics, under noise.

    The best a feedforward can do beside this PD when the sensors are noisy: what is left is
    the PD's reaction to the noise.

    Returns:
        The trial's figures (:func:`replearn.core.trial.trial_metrics`).
    """
    law = NeuralLearning()
    law.reset(Task(a.trajectory, a.model))
    reference = PDFeedforward(kp=law.kp, kd=law.kd, start="model")
    reference.reset(Task(a.trajectory, a.true))  # start='model' on the true robot: exact
    trial = run_trial(
        RigidPlant(a.true),
        reference,
        a.trajectory,
        1,
        TrialSettings(noise=noise),
        np.random.default_rng(seed),
    )
    return trial.metrics()


def reproduce(
    robot: str | None = None, trials: int | None = None, progress: Progress | None = None
) -> CaseResult:
    """Run the neural learning controller on the thesis case and the Panda, check the claims.

    Args:
        robot: None for the thesis's arm and the Panda; a robot name for that robot alone
            (``two_link_ch8`` is the thesis case, with the thesis's model).
        trials: number of trials (default 9).
        progress: called after each trial of each run with (trial, trials, figures).

    Returns:
        The runs (``thesis``, ``thesis+payload``, ``thesis+noise``, then the same for the
        other robot) and the claims, measured.
    """
    n = TRIALS if trials is None else trials
    arms = [arm(None), arm(OTHER_ROBOT)] if robot is None else [arm(robot)]
    runs: dict[str, History] = {}
    out: list[Claim] = []
    notes: list[str] = []
    for a in arms:
        for variant in VARIANTS:
            runs[a.label + variant] = run_variant(a, variant, n, progress)
        floor = noise_floor(a)
        out.extend(claims(a.label, runs, floor))
        net = NeuralLearning()
        net.reset(Task(a.trajectory, a.model))
        notes.append(
            f"{a.label}: true robot {a.true.name}, model {a.model.name}, motion "
            f"'{a.trajectory.name}' over {a.trajectory.duration:g} s, network "
            f"{'-'.join(map(str, net.network.sizes))}, PD kp = "
            f"{np.array2string(net.kp, precision=3)}, kd = {np.array2string(net.kd, precision=3)}."
        )
    notes.append(
        "noise: white, sigma = 5 % (position) and 10 % (velocity) of the RMS of the desired "
        "motion per joint; the reference is the same PD plus the true robot's inverse dynamics "
        "under the same noise, the floor of any feedforward beside this PD."
    )
    notes.append(
        "payload: from trial 2 on, a new draw each trial in +-10 % of the last link's mass; "
        "each trial's network was trained on the previous trial's payload."
    )
    return NeuralCaseResult("ch8", runs, out, notes)


def claims(label: str, runs: dict[str, History], floor: dict[str, float]) -> list[Claim]:
    """The thesis's and the issue's claims on one robot's three runs, each measured.

    Args:
        label: the robot's run label (``thesis``, ``panda``, ...).
        runs: the runs by name, with ``label``, ``label+payload``, ``label+noise``.
        floor: figures of :func:`noise_floor` for that robot.
    """
    plain, payload, noisy = (runs[label + v] for v in VARIANTS)
    last = len(plain)
    out: list[Claim] = []
    e = plain.series("abs_sum_error")
    out.append(
        Claim(
            f"{label} (fig. 8.13): the sum of |e| falls by at least {FALL_FACTOR:g}x by "
            f"trial {last} (rad, summed over samples and joints)",
            {"trial 1": e[0], f"trial {last}": e[-1], "factor": _factor(e)},
            bool(_factor(e) >= FALL_FACTOR),
        )
    )
    ev = plain.series("abs_sum_velocity_error")
    out.append(
        Claim(
            f"{label} (fig. 8.14): the sum of |e'| falls by trial {last} (rad/s)",
            {"trial 1": ev[0], f"trial {last}": ev[-1], "factor": _factor(ev)},
            bool(ev[-1] < ev[0]),
        )
    )
    share = plain.series("feedback_share")
    out.append(
        Claim(
            f"{label} (figs. 8.21-8.22): the feedback's share of the command falls: the "
            f"feedforward takes over (sum|u_fb| / (sum|u_fb| + sum|u_ff|))",
            {
                "trial 1": share[0],
                f"trial {last}": share[-1],
                "largest after trial 1": max(share[1:], default=share[0]),
            },
            bool(share[-1] < share[0] and max(share[1:], default=np.inf) < share[0]),
        )
    )
    ep = payload.series("abs_sum_error")
    out.append(
        Claim(
            f"{label} (figs. 8.15-8.16): with a 10 % payload change every trial it still "
            f"improves (sum of |e|)",
            {
                "trial 1": ep[0],
                f"trial {last}": ep[-1],
                "factor": _factor(ep),
                "worst after trial 1": max(ep[1:], default=ep[0]),
            },
            bool(ep[-1] < ep[0]),
        )
    )
    en = noisy.series("abs_sum_error")
    out.append(
        Claim(
            f"{label} (figs. 8.17-8.20): with 5 % position and 10 % velocity measurement "
            "noise it still improves (sum of |e| of the true state)",
            {"trial 1": en[0], f"trial {last}": en[-1], "factor": _factor(en)},
            bool(en[-1] < en[0]),
        )
    )
    ratio = en[-1] / floor["abs_sum_error"]
    out.append(
        Claim(
            f"{label} (ours): with that noise trial {last} is within {FLOOR_FACTOR:g}x of the "
            "floor, the same PD plus the exact inverse dynamics under the same noise",
            {
                f"trial {last}": en[-1],
                "floor": floor["abs_sum_error"],
                "ratio": ratio,
            },
            bool(ratio <= FLOOR_FACTOR),
        )
    )
    return out


def _factor(series: list[float]) -> float:
    """How many times smaller the last value is than the first."""
    return float(series[0] / series[-1]) if series[-1] > 0 else float("inf")
