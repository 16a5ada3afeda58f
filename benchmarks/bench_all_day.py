"""Defaults that hold: a thousand trials of the default laws, and how far they climb back.

Run: PYTHONPATH=. python benchmarks/bench_all_day.py [--trials 1000] [--duration 1]
     [--robots two_link_ch4 panda] [--laws two-mode pd-feedforward] [--after 50]
     [--as-printed] [--plot docs/all_day.png] [--json PATH] [--compare PATH]
     [--load PATH]

Every case is ``replearn run ROBOT --controller LAW --trials T --duration D`` with the law's
default options (model error 0.2, no noise). For each it prints the best trial and its RMS
error, and the largest RMS position error and RMS velocity error after trial ``--after`` as
multiples of the run's best of each (the target: at most 2), and the largest climb back
after trial ``--after``: max over k of RMS_k / min_{j<k} RMS_j, the error against the best
trial before it (a law still converging has 1 here; one that diverges, its growth).
``--as-printed`` runs the laws
without the Q-filter their defaults add (:func:`replearn.cases.base.as_printed`), as before
it was on. ``--plot`` writes the RMS error per trial of every case on a log scale;
``--json`` keeps every run's RMS errors per trial, and ``--compare`` draws the runs of such
a file (e.g. an ``--as-printed`` one) dashed beside them, without running them again;
``--load`` takes the runs from such a file instead of running them (the table and figure
again).
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

import numpy as np

from replearn import run
from replearn.cases.base import as_printed
from replearn.errors import ReplearnError, ReplearnWarning

ROBOTS = ("two_link_ch4", "panda")
LAWS = ("two-mode", "pd-feedforward")
#: the target: after the first trials no trial's RMS error exceeds this multiple of the best.
BAR = 2.0


def one(robot: str, law: str, trials: int, duration: float, printed: bool) -> dict:
    """One run's RMS position and velocity errors per trial, its status and its time (s)."""
    gains = as_printed(law) if printed else {}
    start = time.perf_counter()
    try:
        history = run(robot, controller=law, trials=trials, duration=duration, gains=gains)
        status = "complete"
    except ReplearnError as exc:  # a DivergenceError carries the trials before it
        history = getattr(exc, "history", None)
        if history is None or not history.trials:
            raise
        status = f"stopped at trial {len(history.trials) + 1}: {str(exc)[:50]}"
    return {
        "rms": np.array(history.series("rms_error")),
        "rms_v": np.array(history.series("rms_velocity_error")),
        "status": status,
        "seconds": time.perf_counter() - start,
    }


def figures(result: dict, after: int) -> dict:
    """Best trial (1-based), its RMS, the max after ``after`` / best of e and of e', the climb."""
    e, v = result["rms"], result["rms_v"]
    best = int(np.argmin(e))
    tail = slice(after, None) if len(e) > after else slice(None)
    before = np.minimum.accumulate(e)[:-1]  # the best of trials 1..k-1, for trial k
    climb = e[1:] / before
    return {
        "climb": float(np.max(climb[max(after - 1, 0) :])) if len(e) > after else 1.0,
        "best_trial": best + 1,
        "best": float(e[best]),
        "error_ratio": float(np.max(e[tail]) / e[best]),
        "velocity_ratio": float(np.max(v[tail]) / np.min(v)),
        "last": float(e[-1]),
    }


def plot(results: dict, path: str, printed: bool, compare: dict | None = None) -> None:
    """RMS error per trial, one panel per robot, one line per law, log scale.

    ``compare``: "ROBOT LAW" -> {"rms": [...]} of other runs, drawn dashed in the same colour.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robots = list(dict.fromkeys(r for r, _ in results))
    fig, axes = plt.subplots(1, len(robots), figsize=(4.2 * len(robots), 3.0), squeeze=False)
    for ax, robot in zip(axes[0], robots, strict=True):
        for (r, law), res in results.items():
            if r != robot:
                continue
            (line,) = ax.semilogy(np.arange(1, len(res["rms"]) + 1), res["rms"], lw=1, label=law)
            other = (compare or {}).get(f"{robot} {law}")
            if other is not None:
                ax.semilogy(
                    np.arange(1, len(other["rms"]) + 1),
                    other["rms"],
                    lw=0.8,
                    ls="--",
                    color=line.get_color(),
                    label=f"{law}, qfilter=0",
                )
        ax.set_title(f"{robot}{' (as printed)' if printed else ''}", fontsize=9)
        ax.set_xlabel("trial", fontsize=8)
        ax.set_ylabel("RMS position error (rad)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, which="major", lw=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    print(f"wrote {path}")


def main() -> None:
    """Run every robot x law and print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=1000)
    p.add_argument("--duration", type=float, default=1.0)
    p.add_argument("--robots", nargs="+", default=list(ROBOTS))
    p.add_argument("--laws", nargs="+", default=list(LAWS))
    p.add_argument("--after", type=int, default=50, help="trials left out of the max")
    p.add_argument("--as-printed", action="store_true", help="without the Q-filter defaults")
    p.add_argument("--plot", help="write the RMS per trial figure here (PNG)")
    p.add_argument("--json", help="write every run's RMS errors per trial here")
    p.add_argument("--compare", help="a --json file whose runs --plot draws dashed beside")
    p.add_argument("--load", help="a --json file: its runs instead of running them")
    args = p.parse_args()
    warnings.simplefilter("ignore", ReplearnWarning)
    print(
        f"{'robot':14s} {'law':16s} {'best trial':>10s} {'best RMS':>9s} {'last RMS':>9s} "
        f"{'max e/best':>10s} {'max ev/best':>11s} {'climb':>6s} {'time':>6s}  status"
    )
    results: dict = {}
    loaded: dict = {}
    if args.load:
        with open(args.load) as f:
            loaded = {tuple(k.split(" ", 1)): v for k, v in json.load(f).items()}
    for robot in args.robots:
        for law in args.laws:
            if args.load:
                res = {k: np.asarray(v) if k.startswith("rms") else v
                       for k, v in loaded[(robot, law)].items()}  # fmt: skip
            else:
                res = one(robot, law, args.trials, args.duration, args.as_printed)
            results[(robot, law)] = res
            f = figures(res, args.after)
            if max(f["error_ratio"], f["velocity_ratio"]) <= BAR:
                flag = ""
            elif f["climb"] <= BAR:
                flag = f"  over {BAR:g}x of the best, still falling after trial {args.after}"
            else:
                flag = f"  climbs back over {BAR:g}x"
            print(
                f"{robot:14s} {law:16s} {f['best_trial']:>10d} {f['best']:>9.2e} "
                f"{f['last']:>9.2e} {f['error_ratio']:>10.2f} {f['velocity_ratio']:>11.2f} "
                f"{f['climb']:>6.2f} "
                f"{res['seconds']:>5.0f}s  {res['status']}{flag}",
                flush=True,
            )
            if args.json and not args.load:
                with open(args.json, "w") as out:
                    json.dump(
                        {
                            f"{r} {lw}": {k: np.asarray(x).tolist() for k, x in v.items()}
                            for (r, lw), v in results.items()
                        },
                        out,
                    )
    if args.plot:
        compare = None
        if args.compare:
            with open(args.compare) as f:
                compare = json.load(f)
        plot(results, args.plot, args.as_printed, compare)


if __name__ == "__main__":
    main()
