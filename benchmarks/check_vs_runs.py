"""The check's verdicts, nominal and robust over an inertia band, against 10-trial runs.

Run: PYTHONPATH=. python benchmarks/check_vs_runs.py [--trials 10] [--duration 1]
     [--band 0.5:2] [--cases WORD ...]

Every case is a law (default gains) on a robot whose true dynamics differ from the model the
law is given: a model error (``model_error``: the model's masses and inertias off by up to
that share) or one of the true robot's realistic differences under the stock model
(``perturb``, ``remove_tool``, ``tool``, ``armature``, ``joint_friction``). For each: the
fast check on the nominal model (``replearn check``'s first lines), the robust check over the
band (its 'robust' line), and the run itself, unsupervised (the law as given). The measured
behaviour over the trials' RMS errors e_1..e_T:

- converged: e_T < e_1 and no trial above 1.5 x the best before it;
- grew: e_T < e_1 but some trial rose above 1.5 x the best before it;
- diverged: e_T >= e_1, or the run stopped on a divergence.

``--at-worst``: instead, the law (given the nominal model) runs on a rigid plant that IS
the nominal model at the band's worst corner (every body's mass and inertia scaled as that
corner says): the robust verdict's own claim, against a run.

A prediction agrees when it says converges (monotonically or not) and the run converged, or
diverges / may diverge and the run grew or diverged; 'marginal' decides nothing. The printed
table is markdown (docs/readings.md, replearn.runs.check).
"""

from __future__ import annotations

import argparse
import time
import warnings

from replearn import run
from replearn.errors import ReplearnError, ReplearnWarning
from replearn.plants import RigidPlant
from replearn.runs.api import build
from replearn.runs.check import CheckOptions, band_corners, check, robust_check
from replearn.runs.config import RunConfig
from replearn.runs.loop import learn

ALL = ("two-mode", "pd-feedforward", "arimoto-pd", "arimoto-d", "norm-optimal", "gradient")


def cases() -> list[tuple[str, str, dict]]:
    """(case's difference, law, the RunConfig fields) for every case of the table."""
    out: list[tuple[str, str, dict]] = []

    def add(name: str, laws: tuple[str, ...], fields: dict) -> None:
        out.extend((name, law, dict(fields)) for law in laws)

    two = {"robot": "two_link_ch4"}
    add("two_link_ch4 --model-error 0.2", (*ALL, "discrete-time"), {**two, "model_error": 0.2})
    add("two_link_ch4 --model-error 0.5", ALL, {**two, "model_error": 0.5})
    panda = {"robot": "panda", "model_error": 0.0}
    add("panda --model-error 0.2", ALL, {"robot": "panda", "model_error": 0.2})
    add("panda --perturb 0.3", ALL, {**panda, "perturb": 0.3, "robot_seed": 1})
    add("panda --remove-tool panda_hand", ALL, {**panda, "remove_tool": "panda_hand"})
    four = ("two-mode", "pd-feedforward", "arimoto-pd", "norm-optimal")
    add("panda --tool 1.0:c=0,0,0.08", four, {**panda, "tool": "1.0:c=0,0,0.08"})
    add("panda --joint-friction panda", four, {**panda, "joint_friction": "panda"})
    ur5 = {"robot": "ur5", "model_error": 0.0}
    add("ur5 --model-error 0.5", four, {"robot": "ur5", "model_error": 0.5})
    add("ur5 --armature 0.1", four, {**ur5, "armature": 0.1})
    kinova = {"robot": "kinova", "model_error": 0.0}
    add("kinova --perturb 0.3", four, {**kinova, "perturb": 0.3, "robot_seed": 1})
    return out


def measured(rms: list[float], stopped: bool) -> str:
    """Converged, grew or diverged (the module's definitions)."""
    if stopped or rms[-1] >= rms[0]:
        return "diverged"
    best = rms[0]
    for e in rms[1:]:
        if e > 1.5 * best:
            return "grew"
        best = min(best, e)
    return "converged"


def agreement(verdict: str, behaviour: str) -> str:
    """Whether a verdict agrees with the measured behaviour ('-' where it decides nothing)."""
    if verdict in ("converges monotonically", "converges"):
        return "agrees" if behaviour == "converged" else "DISAGREES"
    if verdict in ("diverges", "may diverge"):
        return "agrees" if behaviour != "converged" else "pessimistic"
    return "-"


SHORT = {
    "converges monotonically": "monotone", "converges": "converges", "marginal": "marginal",
    "may diverge": "may diverge", "diverges": "diverges", "not checkable": "not checkable",
}  # fmt: skip


def one(name: str, law: str, fields: dict, args: argparse.Namespace) -> dict:
    """The predictions and the run of one case."""
    config = RunConfig(
        **fields, controller=law, trials=args.trials, duration=args.duration, supervise=False
    )
    built = build(config)
    t0 = time.perf_counter()
    nominal = check(built.plant, built.law, built.trajectory, built.nominal)
    band = None
    if nominal.checkable:
        band = robust_check(
            built.plant, built.law, built.trajectory, built.nominal, CheckOptions(band=args.band)
        )
    checked = time.perf_counter() - t0
    stopped = False
    try:
        if args.at_worst and band is not None:
            label = band.worst[0]
            model = built.nominal
            corners = dict(band_corners(model.model.njoints - 1, *band.band))
            plant = RigidPlant(model.with_bodies_scaled(corners[label]))
            history = learn(plant, built.law, built.trajectory, model, trials=args.trials,
                            supervise=False)  # fmt: skip
        else:
            history = run(config)
    except ReplearnError as exc:  # a DivergenceError carries the trials before it
        history = getattr(exc, "history", None)
        if history is None or not len(history):
            raise
        stopped = True
    rms = list(history.series("rms_error"))
    behaviour = measured(rms, stopped)
    return {
        "nominal": nominal,
        "band": band,
        "rms": rms,
        "behaviour": behaviour,
        "check_s": checked,
        "run_s": time.perf_counter() - t0 - checked,
    }


def figures(verdict: str, radius: float | None, norm: float | None) -> str:
    """'verdict (rho, norm)' for a cell."""
    if radius is None or norm is None:
        return SHORT[verdict]
    return f"{SHORT[verdict]} ({radius:.4g}, {norm:.3g})"


def main() -> None:
    """Run the cases and print the markdown table and the counts."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--duration", type=float, default=1.0, help="s (default: 1)")
    parser.add_argument("--band", default="0.5:2")
    parser.add_argument("--cases", nargs="*", default=None, help="keep cases with these words")
    parser.add_argument(
        "--at-worst", action="store_true", help="run on the band's worst corner instead"
    )
    args = parser.parse_args()
    chosen = [
        c for c in cases() if not args.cases or any(w in f"{c[0]} {c[1]}" for w in args.cases)
    ]
    warnings.simplefilter("ignore")  # the laws' warnings (no monotone gain...) and numpy's
    warnings.simplefilter("ignore", ReplearnWarning)
    print(
        f"{len(chosen)} cases, {args.trials} trials of {args.duration:g} s, unsupervised; "
        f"band {args.band}; cells: verdict (spectral radius, ||I - LG||)\n"
    )
    print(
        "| case | law | nominal check | robust check (worst over the band) | e_T / e_1 | "
        "max rise | measured | nominal | robust | check, run s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    counts: dict[str, dict[str, int]] = {"nominal": {}, "robust": {}}
    start = time.perf_counter()
    for name, law, fields in chosen:
        try:
            r = one(name, law, fields, args)
        except ReplearnError as exc:
            print(f"| {name} | {law} | error: {str(exc)[:80]} | | | | | | | |", flush=True)
            continue
        nom, band, rms = r["nominal"], r["band"], r["rms"]
        rise = max((rms[k] / min(rms[:k]) for k in range(1, len(rms))), default=float("nan"))
        a_nom = agreement(nom.verdict, r["behaviour"])
        if band is None:
            robust_cell, a_rob = "-", "-"
        else:
            robust_cell = figures(band.verdict, band.radius, band.norm)
            a_rob = agreement(band.verdict, r["behaviour"])
        counts["nominal"][a_nom] = counts["nominal"].get(a_nom, 0) + 1
        counts["robust"][a_rob] = counts["robust"].get(a_rob, 0) + 1
        print(
            f"| {name} | {law} | {figures(nom.verdict, nom.radius, nom.norm)} | {robust_cell} "
            f"| {rms[-1] / rms[0]:.3g} | {rise:.3g} | {r['behaviour']} | {a_nom} | {a_rob} "
            f"| {r['check_s']:.1f}, {r['run_s']:.1f} |",
            flush=True,
        )
    print()
    for which, c in counts.items():
        print(f"{which}: " + ", ".join(f"{k} {v}" for k, v in sorted(c.items())))
    print(f"wall time {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
