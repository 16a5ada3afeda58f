"""Start-up of the command line beside ``python -c "import numpy"`` (interleaved, min of runs).

    python benchmarks/bench_startup.py [--runs 7] [--source TREE ...]

Times ``replearn --version``, ``replearn --help``, a mistyped flag, and the default run up
to its first trial's row (``replearn --trials 1 --duration 0.2 --quiet``), each as a fresh
``python -m replearn.cli`` process, interleaved with ``import numpy`` so that both see the
same load; prints the minimum wall time of each and its ratio to numpy's. ``--source``
times the same commands on other source trees (PYTHONPATH), e.g. a checkout of an older
commit, in the same interleaved rounds.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

COMMANDS = {
    "import numpy": ["-c", "import numpy"],
    "replearn --version": ["-m", "replearn.cli", "--version"],
    "replearn --help": ["-m", "replearn.cli", "--help"],
    "replearn run --nope (bad flag)": ["-m", "replearn.cli", "run", "--nope"],
    "first trial of the default (0.2 s)": [
        "-m", "replearn.cli", "--trials", "1", "--duration", "0.2", "--quiet",
    ],
}  # fmt: skip


def wall(args: list[str], source: str | None) -> float:
    env = dict(os.environ)
    if source:
        env["PYTHONPATH"] = source
    start = time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, capture_output=True, check=False)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--source", action="append", default=[], help="another source tree")
    args = parser.parse_args()
    trees = [None, *args.source]
    best = {(t, name): float("inf") for t in trees for name in COMMANDS}
    for _ in range(args.runs):
        for tree in trees:
            for name, argv in COMMANDS.items():
                best[tree, name] = min(best[tree, name], wall(argv, tree))
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; min of {args.runs}")
    for tree in trees:
        numpy = best[tree, "import numpy"]
        print(f"\n{tree or 'this checkout'}:")
        for name in COMMANDS:
            t = best[tree, name]
            print(f"  {name:<38} {t:7.3f} s  {t / numpy:5.1f}x import numpy")


if __name__ == "__main__":
    main()
