"""Batches of runs in lockstep against the same runs made one at a time, law by law.

For each law (default: every law of the registry that runs on the rigid plant), ``--runs``
Panda runs of ``--duration`` s at dt = 1 ms (RK4; seeds 1..runs, sensor noise on every
other run, model error 0.1 on every third), made as one batch
(:func:`replearn.runs.batch.run_batch`, both ABA variants: 'loop', pin.aba per run, and
'parallel', pin.abaInParallel) and ``--singles`` of them one at a time with ``replearn.run``
(scaled). Everything is timed whole (build and learning included), CPU time, best of
``--repeat``. The figures of merit: the batch's cost per run-trial over the single run's
(target <= 0.3) and the largest difference from the single runs (target 0: to the bit).

The C++ floor: the ABA calls of the same trial alone (4 per RK4 step), as pin.abaInParallel
over the batch with nothing between them: no loop in any language can step the runs for
less. 'parallel' per run-trial over it: target <= 1.2.

``--sweep``: a 16-run two-mode sweep on the Panda (seeds x model errors) through
``replearn sweep`` with ``--batch 16`` and ``--batch 1`` (one worker), wall time each.

    PYTHONPATH=. python benchmarks/bench_batch.py [--runs 64] [--laws pd,two-mode] [--sweep]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import replearn
from replearn.runs.api import config_of
from replearn.runs.batch import run_batch

TARGET_RATIO, TARGET_FLOOR, TARGET_SWEEP = 0.3, 1.2, 0.4
FIELDS = ("q", "v", "q_measured", "v_measured", "u", "u_feedback", "u_feedforward")


def rigid_laws() -> list[str]:
    """Every law of the registry that runs on the rigid plant."""
    from replearn.controllers.registry import controller_classes
    from replearn.plants.rigid import RigidPlant

    return [n for n, c in controller_classes().items() if issubclass(RigidPlant, c.plants)]


def configs(law: str, runs: int, trials: int, duration: float, dt: float) -> list:
    """The runs: seeds 1..runs, noise on every other run, model error 0.1 on every third."""
    return [
        config_of(
            "panda",
            controller=law,
            trials=trials,
            duration=duration,
            dt=dt,
            noise=k % 2 == 1,
            model_error=0.1 if k % 3 == 2 else 0.0,
            seed=k + 1,
        )
        for k in range(runs)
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


def floor(cfgs: list, repeat: int) -> float:
    """CPU seconds per run-trial of the trial's ABA calls alone (abaInParallel, 4 per step)."""
    from replearn.runs.api import build

    built = build(cfgs[0])
    model, traj = built.plant.robot.model, built.reference.trajectory
    B, N = len(cfgs), traj.steps
    pool = pin.ModelPool(model, 1)
    q = np.ascontiguousarray(np.repeat(traj.q[:1].T, B, axis=1))
    v = np.zeros_like(q)
    tau = np.asarray(np.repeat(built.nominal.gravity(traj.q[0])[:, None], B, axis=1))
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        for _ in range(4 * N):
            pin.abaInParallel(1, pool, q, v, tau)
        best = min(best, time.process_time() - t0)
    return best / B


def bench_law(law: str, args: argparse.Namespace) -> tuple[float, dict[str, tuple[float, float]]]:
    """(single CPU s per trial, {dynamics: (batch CPU s per run-trial, max difference)})."""
    cfgs = configs(law, args.runs, args.trials, args.duration, args.dt)
    picked = np.unique(np.linspace(0, args.runs - 1, args.singles).round().astype(int))
    best = {"single": np.inf, "loop": np.inf, "parallel": np.inf}
    batches = {}
    singles = {}
    for _ in range(args.repeat):  # interleaved, best CPU time of each (as bench_trial.py)
        t0 = time.process_time()
        singles = {int(k): replearn.run(cfgs[k]) for k in picked}
        best["single"] = min(best["single"], time.process_time() - t0)
        for dynamics in ("loop", "parallel"):
            t0 = time.process_time()
            batches[dynamics] = run_batch(cfgs, dynamics=dynamics)
            best[dynamics] = min(best[dynamics], time.process_time() - t0)
    single = best["single"] / (len(picked) * args.trials)
    out = {}
    for dynamics in ("loop", "parallel"):
        diff = max(difference(batches[dynamics][k], h) for k, h in singles.items())
        out[dynamics] = (best[dynamics] / (args.runs * args.trials), diff)
    return single, out


SWEEP_SPEC = """[base]
robot = "panda"
controller = "two-mode"
trials = {trials}
duration = {duration}

[grid]
seed = [1, 2, 3, 4]
model_error = [0.0, 0.1, 0.2, 0.3]
"""


def bench_sweep(args: argparse.Namespace) -> dict[int, float]:
    """Wall seconds of the 16-run two-mode sweep with --batch 16 and --batch 1."""
    times: dict[int, float] = {16: np.inf, 1: np.inf}
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "two_mode.toml"
        spec.write_text(SWEEP_SPEC.format(trials=args.trials, duration=args.duration))
        for r in range(args.repeat):
            for batch in (16, 1):
                out = Path(tmp) / f"b{batch}_{r}.parquet"
                command = [sys.executable, "-m", "replearn", "sweep", str(spec), "--out",
                           str(out), "--workers", "1", "--batch", str(batch),
                           "--quiet"]  # fmt: skip
                if args.fast_dynamics:
                    command.append("--fast-dynamics")
                t0 = time.perf_counter()
                subprocess.run(command, check=True, env=env, capture_output=True)
                times[batch] = min(times[batch], time.perf_counter() - t0)
    return times


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=64)
    parser.add_argument("--singles", type=int, default=3, help="single runs timed and scaled")
    parser.add_argument("--trials", type=int, default=2)
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--dt", type=float, default=1e-3)
    parser.add_argument("--repeat", type=int, default=1, help="best CPU time of this many")
    parser.add_argument("--laws", default="", help="comma-separated (default: every rigid law)")
    parser.add_argument("--sweep", action="store_true", help="also the 16-run two-mode sweep")
    parser.add_argument("--no-laws", action="store_true", help="only the sweep")
    parser.add_argument(
        "--fast-dynamics", action="store_true", help="the sweep's batches on abaInParallel"
    )
    args = parser.parse_args()
    laws = [s for s in args.laws.split(",") if s] or rigid_laws()
    print(
        f"{args.runs} Panda runs of {args.duration:g} s at dt {args.dt * 1e3:g} ms, RK4, "
        f"{args.trials} trials, noise on every other run; {args.singles} single runs timed"
    )
    if not args.no_laws:
        base = floor(configs("pd", args.runs, 1, args.duration, args.dt), args.repeat)
        print(f"C++ floor (4 abaInParallel per step): {1e3 * base:.2f} ms per run-trial")
        print(
            f"{'law':<22}{'single ms':>10}{'loop ms':>9}{'ratio':>7}{'parallel ms':>12}"
            f"{'ratio':>7}{'/floor':>8}{'max diff':>10}  verdict"
        )
        for law in laws:
            single, got = bench_law(law, args)
            (t_loop, d_loop), (t_par, d_par) = got["loop"], got["parallel"]
            diff = max(d_loop, d_par)
            ok = t_loop / single <= TARGET_RATIO and diff == 0.0
            verdict = "ok" if ok else f"target ratio <= {TARGET_RATIO}, diff 0"
            print(
                f"{law:<22}{1e3 * single:>10.1f}{1e3 * t_loop:>9.2f}{t_loop / single:>7.3f}"
                f"{1e3 * t_par:>12.2f}{t_par / single:>7.3f}{t_par / base:>8.2f}{diff:>10.1e}"
                f"  {verdict}",
                flush=True,
            )
    if args.sweep:
        times = bench_sweep(args)
        ratio = times[16] / times[1]
        verdict = "ok" if ratio <= TARGET_SWEEP else f"target <= {TARGET_SWEEP}"
        print(
            f"sweep, 16 two-mode Panda runs, 1 worker: --batch 16 {times[16]:.1f} s, "
            f"--batch 1 {times[1]:.1f} s, ratio {ratio:.3f}  {verdict}"
        )


if __name__ == "__main__":
    main()
