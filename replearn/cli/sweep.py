"""``replearn sweep SPEC.toml``: the subcommand's parser and what it runs.

:mod:`replearn.cli` calls :func:`add_sweep_parser` from ``build_parser`` and
:func:`run_sweep_command` from ``_dispatch``; nothing heavy is imported until a sweep runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from replearn.cli.flags import positive_int
from replearn.errors import ReplearnError, optional_import

#: --fast-dynamics / --no-fast-dynamics -> run_sweep's batch_dynamics.
_DYNAMICS = {True: "parallel", False: "loop"}


def add_sweep_parser(sub: Any, help: str) -> argparse.ArgumentParser:
    """Add ``sweep`` to the subcommands (``sub``: build_parser's ``add_subparsers``)."""
    p = sub.add_parser(
        "sweep",
        help=help,
        description="Run every config of a sweep spec (a [base] RunConfig and [grid] or "
        "[random] axes) on a Dask cluster, writing one row per finished run. Started again "
        "with the same spec and --out, it runs only the runs that have no row yet. A [sweep] "
        "table in the spec may set batch and fast_dynamics (the flags win over it).",
    )
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep spec (TOML)")
    p.add_argument(
        "--out",
        metavar="FILE.parquet",
        help="the results: a folder of Parquet files, read as one table by pyarrow, pandas "
        "or polars (default: SPEC's name with .parquet, beside it)",
    )
    p.add_argument(
        "--scheduler",
        metavar="tcp://HOST:8786",
        help="run on this Dask cluster (default: a local cluster of processes, one per core)",
    )
    p.add_argument(
        "--workers", type=positive_int, metavar="N", help="local worker processes (default: cores)"
    )
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        help="draw the last/first-trial RMS error ratio against each axis (PNG or SVG)",
    )
    p.add_argument(
        "--batch",
        type=positive_int,
        metavar="N",
        help="most runs per task simulated in lockstep (runs of one robot, plant and motion, "
        "any law); 1 turns batching off (default: the spec's [sweep] batch, else 64)",
    )
    p.add_argument(
        "--fast-dynamics",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="a rigid batch's dynamics by Pinocchio's abaInParallel: faster, but its rows "
        "differ from `replearn run`'s by rounding (~1e-12); the default is the exact pin.aba "
        "loop, bit for bit (default: the spec's [sweep] fast_dynamics, else off)",
    )
    p.add_argument(
        "--max-runs",
        type=positive_int,
        metavar="N",
        help="refuse a spec of more runs than this before any is built (default: the "
        "spec's [sweep] max_runs, else 100000)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def scheduler_address(address: str) -> str:
    """A Dask scheduler's address as Dask reads it (``tcp://HOST:PORT``), checked up front.

    Raises:
        ReplearnError: an address Dask cannot read (no port, an unknown protocol).
    """
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, location = parse_address(address)
        if scheme in ("tcp", "tls"):
            parse_host_port(location)
    except (ValueError, TypeError) as exc:
        raise ReplearnError(
            f"--scheduler {address}: not a scheduler's address ({exc}); write "
            "tcp://HOST:8786 (what `dask scheduler` prints)."
        ) from None
    return address


def run_sweep_command(args: argparse.Namespace) -> int:
    """Run ``replearn sweep``: 0 once every run has a row (failed runs are rows too).

    Prints the summary (runs by status, failures by type) on stdout. Ctrl-C: 130 (SIGTERM:
    143) with the finished rows kept.
    """
    from replearn.errors import Terminated
    from replearn.runs.outputs import check_output, refuse_clashes

    optional_import("dask.distributed", "sweep", "replearn sweep")
    optional_import("pyarrow", "sweep", "replearn sweep")
    from replearn.sweep.runner import run_sweep
    from replearn.sweep.spec import load_spec

    if args.scheduler is not None:
        scheduler_address(args.scheduler)
    spec = load_spec(args.spec, max_runs=args.max_runs)
    out = Path(args.out) if args.out else Path(args.spec).with_suffix(".parquet")
    refuse_clashes(
        {"--out": out, "--plot": args.plot}, {"the spec": args.spec, **spec.base.input_files()}
    )
    if args.plot:
        check_output(args.plot, "--plot", (".png", ".svg"))
    try:
        result = run_sweep(
            spec,
            out,
            scheduler=args.scheduler,
            workers=args.workers,
            progress=not args.quiet,
            batch=args.batch,
            batch_dynamics=None if args.fast_dynamics is None else _DYNAMICS[args.fast_dynamics],
        )
    except KeyboardInterrupt as exc:
        partial = getattr(exc, "result", None)  # what run_sweep kept (a SweepResult)
        # By name: under `python -m replearn.cli` the handler's class is __main__.Terminated.
        term = isinstance(exc, Terminated) or type(exc).__name__ == Terminated.__name__
        code, what = (143, "terminated") if term else (130, "interrupted")
        kept = ""
        if partial is not None:
            kept = (
                f"; {partial.skipped + partial.ran} of {partial.total} runs kept in {out} "
                "(the same command finishes the sweep)"
            )
        print(f"replearn: {what}{kept}.", file=sys.stderr)
        return code
    print(result.summary())
    if args.plot:
        result.plot(args.plot)
        print(f"figure: {args.plot}")
    return 0
