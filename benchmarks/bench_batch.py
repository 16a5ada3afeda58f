"""A batch of runs in lockstep against the same runs made one at a time.

64 Panda runs of 2 s at dt = 1 ms (RK4, sensor noise on) under pd-feedforward, differing in
beta and seed, made as one batch (:func:`replearn.runs.batch.run_batch`, both ABA variants) and,
in the same process, a few of them one at a time with ``replearn.run`` (scaled: 64 single
runs take too long here). Both are timed whole (build included), interleaved, best CPU time
of ``--repeat``; the figure of merit is the per-trial cost per run of the batch over the
single run's (target <= 0.3), with the largest difference between the batch's runs and the
single runs (target <= 1e-9).

    PYTHONPATH=. python benchmarks/bench_batch.py [--runs 64] [--singles 4] [--repeat 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import replearn
from replearn.runs.api import config_of
from replearn.runs.batch import run_batch

TARGET_RATIO, TARGET_DIFF = 0.3, 1e-9
FIELDS = ("q", "v", "q_measured", "v_measured", "u", "u_feedback", "u_feedforward")


def configs(runs: int, trials: int, duration: float, dt: float) -> list:
    """The runs: beta from 0.3 to 1.2, seeds 1..runs, noise on."""
    betas = np.linspace(0.3, 1.2, runs)
    return [
        config_of(
            "panda",
            controller="pd-feedforward",
            trials=trials,
            duration=duration,
            dt=dt,
            noise=True,
            seed=k + 1,
            gains={"beta": float(b)},
        )
        for k, b in enumerate(betas)
    ]


def difference(a, b) -> float:
    """Largest |a - b| over every array of every trial and every figure of two Histories."""
    assert a.status == b.status and len(a) == len(b), (a.status, b.status)
    d = 0.0
    for ta, tb in zip(a.trials, b.trials, strict=True):
        for f in FIELDS:
            d = max(d, float(np.abs(getattr(ta, f) - getattr(tb, f)).max()))
    for ma, mb in zip(a.metrics(), b.metrics(), strict=True):
        d = max(d, max(abs(ma[k] - mb[k]) for k in ma))
    return d


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=64)
    parser.add_argument("--singles", type=int, default=4, help="single runs timed and scaled")
    parser.add_argument("--trials", type=int, default=2)
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--dt", type=float, default=1e-3)
    parser.add_argument("--repeat", type=int, default=2, help="best CPU time of this many")
    args = parser.parse_args()
    cfgs = configs(args.runs, args.trials, args.duration, args.dt)
    picked = np.unique(np.linspace(0, args.runs - 1, args.singles).round().astype(int))

    best = {"single": np.inf, "parallel": np.inf, "loop": np.inf}
    batches = {}
    for _ in range(args.repeat):  # interleaved, best CPU time of each (as bench_trial.py)
        t0 = time.process_time()
        singles = {int(k): replearn.run(cfgs[k]) for k in picked}
        best["single"] = min(best["single"], time.process_time() - t0)
        for dynamics in ("parallel", "loop"):
            t0 = time.process_time()
            batches[dynamics] = run_batch(cfgs, dynamics=dynamics)
            best[dynamics] = min(best[dynamics], time.process_time() - t0)
    t_single = best["single"] / (len(picked) * args.trials)

    print(
        f"{args.runs} Panda runs of {args.duration:g} s at dt {args.dt * 1e3:g} ms, RK4, noise, "
        f"pd-feedforward (beta 0.3..1.2, seeds 1..{args.runs}), {args.trials} trials each"
    )
    print(f"single run ({len(picked)} timed): {1e3 * t_single:8.1f} ms per trial")
    print(f"{'batch':<22}{'ms/trial/run':>13}{'ratio':>8}{'max diff':>11}  verdict")
    for dynamics in ("parallel", "loop"):
        histories = batches[dynamics]
        t_batch = best[dynamics] / (args.runs * args.trials)
        diff = max(difference(histories[k], h) for k, h in singles.items())
        ratio = t_batch / t_single
        ok = ratio <= TARGET_RATIO and diff <= TARGET_DIFF
        verdict = "ok" if ok else f"target ratio <= {TARGET_RATIO}, diff <= {TARGET_DIFF:g}"
        label = f"{dynamics} ({'abaInParallel' if dynamics == 'parallel' else 'pin.aba loop'})"
        print(f"{label:<22}{1e3 * t_batch:>13.2f}{ratio:>8.3f}{diff:>11.2e}  {verdict}")


if __name__ == "__main__":
    main()
