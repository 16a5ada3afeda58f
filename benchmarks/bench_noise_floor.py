"""Learning laws under sensor noise against the noise floor, Panda, --noise, 30 trials.

Run: PYTHONPATH=. python benchmarks/bench_noise_floor.py [duration ...] [--floor-only]

For each trial length (s; default 1 8) it prints, for the floor (the PD the laws run plus
the exact inverse-dynamics feedforward, nothing learned: :func:`floor_rms`) and for
two-mode, pd-feedforward and norm-optimal with their noise defaults (model error 0.2):
the mean of the last 10 trials over the floor's, the largest of the last 10 over the best
trial (of all 30, and of the last 10), and the same for the paired ratio law_k / floor_k
(same seed, so trial k of both sees the same noise samples). ``--floor-only`` prints the
floor's trial-to-trial scatter alone. A 1 s trial costs ~0.05 s (floor, two-mode,
pd-feedforward) and ~0.35 s (norm-optimal, its learning step) on one core. The laws run as
given (``supervise=False``: the trial loop's supervisor would act on the noise's scatter).
"""

from __future__ import annotations

import sys
import time
import warnings

import numpy as np

from replearn import run
from replearn.controllers.pd_feedforward import PDFeedforward
from replearn.errors import ReplearnWarning
from replearn.runs.api import build, config_of
from replearn.runs.loop import learn
from replearn.runs.simulate import MeasurementNoise, TrialSettings

LAWS = ("two-mode", "pd-feedforward", "norm-optimal")


class ExactFeedforwardPD(PDFeedforward):
    """The noise floor: pd-feedforward's PD plus the TRUE robot's inverse dynamics along q_d.

    Nothing is learned, so what error is left is what the noise alone leaves (through the
    PD the laws run, its gains from the nominal model as theirs are).
    """

    name = "pd-exact-feedforward"

    def __init__(self, true_robot, **values):
        super().__init__(**values)
        self.true_robot = true_robot

    def reset(self, task):
        super().reset(task)
        tr = task.trajectory
        inverse = self.true_robot.inverse_dynamics
        self.H = np.array([inverse(tr.q[i], tr.v[i], tr.a[i]) for i in range(tr.steps)])

    def learn(self, trial):
        pass


def floor_rms(duration: float, trials: int = 30, seed: int = 0) -> np.ndarray:
    """Per-trial RMS error of the noise floor on the Panda (same noise samples as a law's run)."""
    built = build(config_of("panda", controller="pd-feedforward", noise=True, duration=duration))
    law = ExactFeedforwardPD(built.true_robot)
    settings = TrialSettings(noise=MeasurementNoise())
    plant, reference, nominal = built.plant, built.reference, built.nominal
    history = learn(
        plant, law, reference, nominal, trials=trials, settings=settings, seed=seed, supervise=False
    )
    return np.asarray(history.series("rms_error"))


def law_rms(
    controller: str, duration: float, trials: int = 30, seed: int = 0, supervise: bool = False
) -> np.ndarray:
    """Per-trial RMS error of a law with its noise defaults (model error 0.2, the default).

    ``supervise``: with the trial loop's supervisor (off: the law as given, these figures).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ReplearnWarning)
        history = run(
            "panda",
            controller=controller,
            noise=True,
            trials=trials,
            duration=duration,
            seed=seed,
            supervise=supervise,
        )
    return np.asarray(history.series("rms_error"))


def figures(rms: np.ndarray, floor: np.ndarray) -> dict[str, float]:
    """The must-show's figures of one run beside the floor's run (same seed)."""
    last, paired = rms[-10:], rms[-10:] / floor[-10:]
    return {
        "mean10/floor": float(last.mean() / floor[-10:].mean()),
        "max10/best30": float(last.max() / rms.min()),
        "max10/best10": float(last.max() / last.min()),
        "paired max/min": float(paired.max() / paired.min()),
        "rise": float(np.mean(rms[20:30] / floor[20:30]) / np.mean(rms[10:20] / floor[10:20])),
    }


def main(*args: str) -> None:
    durations = [float(a) for a in args if not a.startswith("--")] or [1.0, 8.0]
    for duration in durations:
        t = time.perf_counter()
        floor = floor_rms(duration)
        scatter = floor.std(ddof=1) / floor.mean()
        f = figures(floor, floor)
        print(
            f"{duration:g} s floor: mean {floor.mean():.3e} rad, scatter {scatter:.1%}, "
            f"max10/best30 {f['max10/best30']:.3f}, max10/best10 {f['max10/best10']:.3f} "
            f"({time.perf_counter() - t:.0f} s)",
            flush=True,
        )
        if "--floor-only" in args:
            continue
        for law in LAWS:
            t = time.perf_counter()
            f = figures(law_rms(law, duration), floor)
            text = ", ".join(f"{k} {v:.3f}" for k, v in f.items())
            print(f"{duration:g} s {law}: {text} ({time.perf_counter() - t:.0f} s)", flush=True)


if __name__ == "__main__":
    main(*sys.argv[1:])
