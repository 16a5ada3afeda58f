"""Sweep throughput: a 16-run sweep on 2 local Dask workers against 1, side by side.

Each cluster (a LocalCluster of processes, one thread each, as `replearn sweep` starts) is
started and warmed (replearn imported on every worker) before the clock; then the same
16-run sweep is written to a fresh folder, alternating 1 and 2 workers ``--repeat`` times.
Prints each measurement, the best throughput of each (runs/s) and their ratio (the target
on a 2-core machine: at least 1.6x). Beside each time: the CPU time the workers got, as
cores on average; where other processes hold the cores, 2 workers get less than 2 and the
ratio falls with it (the machine's load average is printed at the end).

    python benchmarks/bench_sweep.py [--repeat 2]
"""

from __future__ import annotations

import argparse
import logging
import os
import tempfile
import time
from pathlib import Path

#: 16 runs of about half a second each on the ch. 4 arm.
SPEC = {
    "base": {
        "robot": "two_link_ch4",
        "controller": "pd-feedforward",
        "trials": 5,
        "duration": 2.0,
        "dt": 5e-4,
    },
    "grid": {"gains.beta": [0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6], "model_error": [0.1, 0.2]},
}


def _warm() -> None:
    import replearn.runs.api  # noqa: F401
    import replearn.sweep.runner  # noqa: F401


def _cpu() -> float:
    return time.process_time()


def measure(client, folder: Path) -> tuple[float, float]:
    """Wall time of the sweep, and the CPU time its workers got meanwhile (s)."""
    from replearn.sweep import run_sweep

    before = client.run(_cpu)
    start = time.perf_counter()
    result = run_sweep(SPEC, folder, client=client, progress=False)
    elapsed = time.perf_counter() - start
    cpu = sum(client.run(_cpu).values()) - sum(before.values())
    assert result.ran == 16 and result.counts() == {"complete": 16}, result.summary()
    return elapsed, cpu


def main() -> None:
    from dask.distributed import Client, LocalCluster

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    logging.getLogger("distributed").setLevel(logging.ERROR)

    clusters = {}
    for n in (1, 2):
        t = time.perf_counter()
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
        client.run(_warm)
        clusters[n] = (cluster, client)
        print(f"{n} worker(s): cluster up and warm in {time.perf_counter() - t:.2f} s")

    times: dict[int, list[float]] = {1: [], 2: []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeat):
            for n in (1, 2):
                elapsed, cpu = measure(clusters[n][1], Path(tmp) / f"w{n}-{k}.parquet")
                times[n].append(elapsed)
                print(
                    f"  {n} worker(s), round {k + 1}: 16 runs in {elapsed:.2f} s "
                    f"({16 / elapsed:.2f} runs/s); the workers got {cpu:.2f} CPU s, "
                    f"{cpu / elapsed:.2f} cores on average"
                )
    for cluster, client in clusters.values():
        client.close()
        cluster.close()

    best = {n: 16 / min(ts) for n, ts in times.items()}
    print(f"1 worker:  {best[1]:.2f} runs/s (best of {args.repeat})")
    print(f"2 workers: {best[2]:.2f} runs/s (best of {args.repeat})")
    print(f"ratio 2/1: {best[2] / best[1]:.2f}x (target >= 1.6x on 2 cores)")
    print(f"cores: {os.cpu_count()}, load average now: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
