"""Peak memory of a long run: 30 s Panda trials at dt = 1 ms, 2 trials against 8.

A History keeps the figures of every trial but the time series of only the first, the best
and the last (``keep = "first-best-last"``, the default), so 8 trials should cost about what
2 do (target: within 30 MB); ``keep = "all"`` keeps every trial's (about 13 MB per 30 s Panda
trial: seven (30001, 7) float arrays and two-mode's S_hat). Each run is made in a fresh
subprocess (``replearn.run("panda", trials=N, duration=30)``, the default law), which
reports its peak resident set (``ru_maxrss``) and, with ``--tracemalloc``, the peak of the
memory Python and numpy allocated (``tracemalloc``, slower).

    python benchmarks/bench_memory.py [--duration 30] [--trials 2 8] [--keep first-best-last all]
                                      [--tracemalloc]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

TARGET_MB = 30.0


def child(trials: int, duration: float, keep: str, traced: bool) -> None:
    """Run once and print its figures as one JSON line."""
    import tracemalloc
    import warnings

    import replearn

    warnings.simplefilter("ignore")
    if traced:
        tracemalloc.start()
    start = time.perf_counter()
    history = replearn.run("panda", trials=trials, duration=duration, keep=keep)
    seconds = time.perf_counter() - start
    out = {
        "trials": len(history),
        "kept": list(history.kept),
        "seconds": seconds,
        "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }
    if traced:
        out["traced_peak_mb"] = tracemalloc.get_traced_memory()[1] / 2**20
    print(json.dumps(out))


def measure(trials: int, duration: float, keep: str, traced: bool) -> dict:
    """One run in a fresh interpreter."""
    argv = [sys.executable, __file__, "--child", str(trials), "--duration", str(duration)]
    argv += ["--keep", keep] + (["--tracemalloc"] if traced else [])
    done = subprocess.run(argv, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    """Print the peaks of each keep and number of trials, and the differences."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=30.0, help="trial length, s")
    p.add_argument("--trials", type=int, nargs=2, default=(2, 8), metavar=("FEW", "MANY"))
    p.add_argument("--keep", nargs="+", default=["first-best-last"], help="keep values to run")
    p.add_argument("--tracemalloc", action="store_true", help="also the traced peak (slower)")
    p.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child is not None:
        child(args.child, args.duration, args.keep[0], args.tracemalloc)
        return
    few, many = args.trials
    print(f"panda, {args.duration:g} s trials at dt 1 ms, the default law; fresh process per run")
    for keep in args.keep:
        a = measure(few, args.duration, keep, args.tracemalloc)
        b = measure(many, args.duration, keep, args.tracemalloc)
        for r in (a, b):
            traced = f", traced peak {r['traced_peak_mb']:7.1f} MB" if "traced_peak_mb" in r else ""
            print(
                f"keep {keep:16s} {r['trials']:3d} trials (kept {r['kept']}): peak RSS "
                f"{r['max_rss_mb']:7.1f} MB{traced} ({r['seconds']:.0f} s)"
            )
        rss = b["max_rss_mb"] - a["max_rss_mb"]
        line = f"keep {keep}: {many} trials - {few} trials = {rss:+.1f} MB peak RSS"
        if "traced_peak_mb" in a:
            line += f", {b['traced_peak_mb'] - a['traced_peak_mb']:+.1f} MB traced"
        verdict = "within" if rss <= TARGET_MB else "ABOVE"
        print(f"{line} ({verdict} the target of {TARGET_MB:g} MB)")


if __name__ == "__main__":
    main()
