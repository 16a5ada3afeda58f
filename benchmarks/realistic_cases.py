"""Learning laws on robots that differ from their URDF the way real ones do.

Run: PYTHONPATH=. python benchmarks/realistic_cases.py [--trials 10] [--duration S]
     [--cases WORD ...] [--laws LAW ...] [--out FILE.jsonl]
     PYTHONPATH=. python benchmarks/realistic_cases.py --table FILE.jsonl ...

Every case is a true robot (plant side only: the laws' model is the stock URDF, model
error 0) with some of replearn's realistic differences: bodies perturbed +-30 %
(``perturb``, two seeds per arm, on the Panda, UR5, xArm7, Kinova and two arms of our own
making that no default was tuned on: a 4-link planar arm and the Unitree Z1), the Panda
without its hand under the stock model (with and without the Panda's identified
friction), a tool it does not know, armature, delays of 1-2 samples, encoder rounding, and
all of them at once; each case with a measurement delay again with the law told of it
(``known_delay``, the case's name + ", known"). Each case runs under two-mode,
pd-feedforward and norm-optimal with default gains (the default supervisor on). Per case
and law it records every trial's RMS error and clipped steps (one JSON line per run into
``--out``), and prints trial T / trial 1 RMS error (T = --trials), trial 5 / trial 1, the
share of steps whose command was clipped at the effort limits over the trials after trial
4, and, with a measurement delay of k samples, trial T over the floor RMS(q_d' k dt) that
no law ignoring the delay can go below (a law told of the delay can). ``--cases`` keeps the
cases whose name contains one of the words; ``--duration`` shortens every motion (default:
each motion's own). ``--table`` prints the table of saved
lines (the last line of each case and law wins) with the bars of issue 21.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from replearn import run
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.model.planar_arm import planar_arm_urdf
from replearn.runs.config import RunConfig

LAWS = ("two-mode", "pd-feedforward", "norm-optimal")

#: 2 pi / 2^20: a 20-bit encoder on the joint side, rad.
ENCODER = 2 * np.pi / 2**20

#: The bars of issue 21: two-mode's trial 10 / trial 1, the clipped share after trial 4,
#: and norm-optimal's trial 5 / trial 1.
BAR_TWO_MODE = 0.10
BAR_CLIPPED = 0.10
BAR_NORM_OPTIMAL = 0.001

#: A 4-link planar arm of our own (kg, m): heavy at the base, light at the tip.
PLANAR4 = ((3.0, 2.0, 1.2, 0.6), (0.45, 0.4, 0.3, 0.2))


def planar4_path() -> str:
    """Write the 4-link planar arm's URDF into a temporary folder; its path."""
    path = Path(tempfile.gettempdir()) / "replearn_realistic_planar4.urdf"
    path.write_text(planar_arm_urdf(*PLANAR4, name="planar4"))
    return str(path)


def cases() -> dict[str, dict]:
    """Case name -> the RunConfig fields that make its true robot (model error 0 unless named)."""
    out: dict[str, dict] = {}
    arms = {"panda": "panda", "ur5": "ur5", "xarm7": "xarm7", "kinova": "kinova",
            "planar4": planar4_path(), "z1": "z1"}  # fmt: skip
    for arm, robot in arms.items():
        for seed in (1, 2):
            out[f"{arm} perturb 0.3 seed {seed}"] = {"robot": robot, "perturb": 0.3, "seed": seed}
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
    # the default model error (0.2, the model's bodies scaled) on top of the friction cases
    out["panda friction, model error 0.2"] = {"robot": "panda", "joint_friction": "panda",
                                              "model_error": 0.2}  # fmt: skip
    out["panda no hand + friction, model error 0.2"] = {**hand, "joint_friction": "panda",
                                                        "model_error": 0.2}  # fmt: skip
    # the same measure delays with the law told of them (known_delay): ", known"
    for name, fields in list(out.items()):
        if fields.get("measure_delay"):
            out[f"{name}, known"] = {**fields, "known_delay": fields["measure_delay"]}
    return out


def one(fields: dict, law: str, trials: int, duration: float | None) -> dict[str, object]:
    """One case under one law: every trial's RMS error (rad) and clipped steps, the floor."""
    config = RunConfig(
        **({"model_error": 0.0} | fields), controller=law, trials=trials, duration=duration
    )
    try:
        history = run(config)
    except ReplearnError as exc:  # a DivergenceError carries the trials before it
        history = getattr(exc, "history", None)
        if history is None or not history.summaries:
            return {"status": f"error: {str(exc)[:60]}"}
        status = f"stopped at trial {len(history.summaries) + 1}"
    else:
        status = str(history.status)
    desired = history.trials[0].desired
    k = int(fields.get("measure_delay", 0))
    floor = float(np.sqrt(np.mean(np.square(desired.v * k * history.dt)))) if k else None
    return {
        "rms": [s.rms_error for s in history.summaries],
        "clipped": [s.saturated_steps for s in history.summaries],
        "steps": int(history.trials[0].u.shape[0]),
        "floor": floor,
        "status": status,
    }


def figures(r: dict) -> dict[str, float | None]:
    """Trial T / 1, trial 5 / 1, clipped share after trial 4, trial T / floor of a record."""
    rms, clipped = r["rms"], r["clipped"]
    later = clipped[4:]
    return {
        "last": rms[-1] / rms[0],
        "fifth": rms[4] / rms[0] if len(rms) >= 5 else None,
        "clipped": sum(later) / (r["steps"] * len(later)) if later else None,
        "floor": rms[-1] / r["floor"] if r.get("floor") else None,
    }


def table(paths: list[str]) -> None:
    """Print the markdown table of saved records with the bars' pass/fail."""
    found: dict[tuple[str, str], dict] = {}
    for path in paths:
        for line in Path(path).read_text().splitlines():
            r = json.loads(line)
            found[r["case"], r["law"]] = r
    names = list(dict.fromkeys(case for case, _ in found))

    def num(x: float | None, digits: int = 3) -> str:
        return "-" if x is None else f"{x:.{digits}f}" if x >= 10**-digits else f"{x:.1e}"

    print("| case | two-mode T/1 | pd-ff T/1 | norm-opt T/1 | norm-opt 5/1 | clipped > 4 "
          "(2m / pd / no) | T / floor (2m / pd / no) | bars |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for case in names:
        rec = {law: found.get((case, law)) for law in LAWS}
        fig = {law: figures(r) if r and "rms" in r else None for law, r in rec.items()}
        cells = [num(f["last"]) if f else "-" for f in fig.values()]
        no = fig["norm-optimal"]
        cells.append(num(no["fifth"], 4) if no else "-")
        cells.append(" / ".join(num(f["clipped"]) if f else "-" for f in fig.values()))
        cells.append(" / ".join(num(f["floor"], 2) if f else "-" for f in fig.values()))
        tm = fig["two-mode"]
        bars = []
        if tm:
            ok = tm["last"] <= BAR_TWO_MODE and (tm["clipped"] or 0) <= BAR_CLIPPED
            bars.append(f"2m {'pass' if ok else 'FAIL'}")
        if no and no["fifth"] is not None:
            bars.append(f"no {'pass' if no['fifth'] <= BAR_NORM_OPTIMAL else 'FAIL'}")
        print(f"| {case} | " + " | ".join(cells) + f" | {', '.join(bars)} |")


def main() -> None:
    """Run the cases and print (and save) each run's figures, or print a saved table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--duration", type=float, default=None, help="s (default: the motion's)")
    parser.add_argument("--cases", nargs="*", default=None, help="keep names with these words")
    parser.add_argument("--laws", nargs="*", default=list(LAWS))
    parser.add_argument("--out", default=None, help="append one JSON line per run here")
    parser.add_argument("--table", nargs="*", default=None, help="print the table of these")
    args = parser.parse_args()
    if args.table is not None:
        table(args.table)
        return
    chosen = {
        name: fields
        for name, fields in cases().items()
        if not args.cases or any(word in name for word in args.cases)
    }
    warnings.simplefilter("ignore", ReplearnWarning)
    size = f"{args.trials} trials, duration {args.duration or 'each motion'}"
    print(f"{len(chosen)} cases x {len(args.laws)} laws, {size}; model error 0", flush=True)
    head = f"{'case':32s} {'law':15s} {'RMS 1':>10s} {'RMS T':>10s} {'T/1':>7s} {'5/1':>8s}"
    print(head + f" {'clip>4':>7s} {'T/floor':>7s}  status   time", flush=True)
    start = time.perf_counter()
    for name, fields in chosen.items():
        for law in args.laws:
            t0 = time.perf_counter()
            r = one(fields, law, args.trials, args.duration)
            took = time.perf_counter() - t0
            if args.out:
                with open(args.out, "a") as f:
                    f.write(json.dumps({"case": name, "law": law, "seconds": took, **r}) + "\n")
            if "rms" not in r:
                print(f"{name:32s} {law:15s} {r['status']}", flush=True)
                continue
            g = figures(r)
            fifth = f"{g['fifth']:8.2e}" if g["fifth"] is not None else f"{'':>8s}"
            clip = f"{g['clipped']:7.3f}" if g["clipped"] is not None else f"{'':>7s}"
            low = f"{g['floor']:7.3f}" if g["floor"] is not None else f"{'':>7s}"
            print(
                f"{name:32s} {law:15s} {r['rms'][0]:10.3e} {r['rms'][-1]:10.3e} {g['last']:7.3f} "
                f"{fifth} {clip} {low}  {r['status']}  {took:.1f} s",
                flush=True,
            )
    print(f"wall time {time.perf_counter() - start:.0f} s", flush=True)


if __name__ == "__main__":
    main()
