"""Learning laws on robots that differ from their URDF the way real ones do.

Run: PYTHONPATH=. python benchmarks/realistic_cases.py [--trials 10] [--duration S]
     [--cases WORD ...] [--laws LAW ...]

Every case is a true robot (plant side only: the laws' model is the stock URDF, model
error 0) with some of replearn's realistic differences: bodies perturbed +-30 %
(``perturb``, two seeds per arm), the Panda without its hand under the stock model (with
and without the Panda's identified friction), a tool it does not know, armature, delays of
1-2 samples, encoder rounding, and all of them at once. Each case runs under two-mode,
pd-feedforward and norm-optimal with default gains, and the table gives trial T / trial 1
RMS error (T = --trials), and the share of samples whose command was clipped at the effort
limits over the trials after trial 4. ``--cases`` keeps the cases whose name contains one
of the words; ``--duration`` shortens every motion (default: each motion's own).
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from replearn import run
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.runs.config import RunConfig

LAWS = ("two-mode", "pd-feedforward", "norm-optimal")

#: 2 pi / 2^20: a 20-bit encoder on the joint side, rad.
ENCODER = 2 * np.pi / 2**20


def cases() -> dict[str, dict]:
    """Case name -> the RunConfig fields that make its true robot (model error 0 for all)."""
    out: dict[str, dict] = {}
    for arm in ("panda", "ur5", "xarm7", "kinova"):
        for seed in (1, 2):
            out[f"{arm} perturb 0.3 seed {seed}"] = {"robot": arm, "perturb": 0.3, "seed": seed}
    hand = {"robot": "panda", "remove_tool": "panda_hand"}
    out["panda no hand"] = hand
    out["panda no hand + friction"] = {**hand, "joint_friction": "panda"}
    out["panda + 1 kg tool"] = {"robot": "panda", "tool": "1.0:c=0,0,0.08"}
    out["panda armature 0.1"] = {"robot": "panda", "armature": 0.1}
    for k in (1, 2):
        out[f"panda measure delay {k}"] = {"robot": "panda", "measure_delay": k}
        out[f"panda command delay {k}"] = {"robot": "panda", "command_delay": k}
    out["panda delays 1+1"] = {"robot": "panda", "measure_delay": 1, "command_delay": 1}
    out["ur5 delays 1+1"] = {"robot": "ur5", "measure_delay": 1, "command_delay": 1}
    out["panda 20-bit encoder"] = {"robot": "panda", "encoder_resolution": ENCODER}
    out["panda all at once"] = {
        **hand,
        "perturb": 0.3,
        "joint_friction": "panda",
        "armature": 0.05,
        "measure_delay": 1,
        "command_delay": 1,
        "encoder_resolution": ENCODER,
    }
    out["ur5 perturbed + delays 1+2"] = {
        "robot": "ur5",
        "perturb": 0.3,
        "measure_delay": 1,
        "command_delay": 2,
    }
    return out


def one(fields: dict, law: str, trials: int, duration: float | None) -> dict[str, object]:
    """The figures of one case under one law: RMS of trial 1 and T, clipped share after 4."""
    config = RunConfig(**fields, controller=law, trials=trials, duration=duration, model_error=0.0)
    try:
        history = run(config)
    except ReplearnError as exc:  # a DivergenceError carries the trials before it
        history = getattr(exc, "history", None)
        if history is None or not history.trials:
            return {"status": f"error: {str(exc)[:60]}"}
        status = f"diverged at trial {len(history.trials) + 1}"
    else:
        status = "ok"
    rms = [t.metrics()["rms_error"] for t in history.trials]
    later = history.trials[4:]
    clipped = (
        sum(t.saturated_steps for t in later) / sum(t.u.shape[0] for t in later)
        if later
        else float("nan")
    )
    return {"first": rms[0], "last": rms[-1], "clipped": clipped, "status": status}


def main() -> None:
    """Run the cases and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--duration", type=float, default=None, help="s (default: the motion's)")
    parser.add_argument("--cases", nargs="*", default=None, help="keep names with these words")
    parser.add_argument("--laws", nargs="*", default=list(LAWS))
    args = parser.parse_args()
    chosen = {
        name: fields
        for name, fields in cases().items()
        if not args.cases or any(word in name for word in args.cases)
    }
    warnings.simplefilter("ignore", ReplearnWarning)
    print(f"{len(chosen)} cases x {len(args.laws)} laws, {args.trials} trials, duration "
          f"{args.duration or 'each motion'}; model error 0 (the stock URDF)")  # fmt: skip
    head = f"{'case':32s} {'law':15s} {'RMS 1':>10s} {'RMS T':>10s} {'T/1':>7s} {'clip>4':>7s}"
    print(head + "  status   time")
    start = time.perf_counter()
    for name, fields in chosen.items():
        for law in args.laws:
            t0 = time.perf_counter()
            r = one(fields, law, args.trials, args.duration)
            took = time.perf_counter() - t0
            if "first" not in r:
                print(f"{name:32s} {law:15s} {'':>10s} {'':>10s} {'':>7s} {'':>7s}  {r['status']}")
                continue
            ratio = r["last"] / r["first"]
            print(
                f"{name:32s} {law:15s} {r['first']:10.3e} {r['last']:10.3e} {ratio:7.3f} "
                f"{r['clipped']:7.3f}  {r['status']}  {took:.1f} s"
            )
    print(f"wall time {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
