"""The compiled trial against the Python trial and a plain C++ loop of the same work.

One 2 s trial at dt = 1 ms with RK4 under pd-feedforward (after one learning step, so the
table is non-zero), on the thesis two-link arm and on the Panda, three ways, interleaved in
one run: replearn's Python loop (``run_trial``, compiled='off'), the compiled trial
(compiled='on', :mod:`replearn.runs.compiled`), and ``reference_trial.cpp`` beside this file, a
plain C++ loop of the same work on Pinocchio's header-only aba at -O3, built here and called
through ctypes. Median CPU time of this thread over ``--repeat`` (the machine is shared: CPU
time counts the work, not the waiting) and the wall-clock median. Figure of merit: compiled /
C++ loop (target <= 1.2). Also: max |q diff| of the compiled trial from the Python one.

    PYTHONPATH=. python benchmarks/bench_compiled_trial.py [--repeat 15]
"""

from __future__ import annotations

import argparse
import ctypes
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from replearn.runs import compiled
from replearn.runs.simulate import TrialSettings, run_trial

sys.path.insert(0, str(Path(__file__).parent))
from bench_trial import prepare  # noqa: E402

TARGET = 1.2
REFERENCE = Path(__file__).with_name("reference_trial.cpp")
_d = ctypes.POINTER(ctypes.c_double)


def build_reference(out: Path) -> float:
    """Compile reference_trial.cpp (header-only aba, -O3); the seconds it took."""
    chain = compiled.toolchain()
    if isinstance(chain, str):
        raise SystemExit(f"cannot build the C++ loop: {chain}")
    flags = [f for f in compiled.FLAGS if f not in ("-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",)]
    flags = [f for f in flags if f != "-ffp-contract=off"] + ["-Wno-deprecated-declarations"]
    lib = chain.prefix / "lib"
    cmd = [
        chain.compiler, *flags, f"-I{chain.prefix / 'include'}", f"-I{chain.eigen}",
        str(REFERENCE), "-o", str(out), f"-L{lib}", "-lboost_serialization", f"-Wl,-rpath,{lib}",
    ]  # fmt: skip
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True)
    return time.perf_counter() - t0


def load_reference(so: Path) -> ctypes.CDLL:
    """The built C++ loop's library, its two functions typed."""
    ref = ctypes.CDLL(str(so))
    ref.ref_new.restype = ctypes.c_void_p
    ref.ref_new.argtypes = [ctypes.c_char_p]
    ref.ref_trial.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_long, ctypes.c_double]
    ref.ref_trial.argtypes += [_d] * 11
    return ref


def reference_call(lib, plant, law, traj):
    """A call that runs the C++ loop's trial once (the model loaded once, outside)."""
    handle = ctypes.c_void_p(lib.ref_new(plant.robot.model.saveToString().encode()))
    n, N = plant.dof, traj.steps
    x = np.concatenate([traj.q[0], traj.v[0]])
    ins = [np.ascontiguousarray(a, float) for a in (x, traj.q, traj.v, law.kp, law.kd, law.H)]
    effort = np.ascontiguousarray(plant.robot.limits.effort, float)
    Q, V = np.empty((N + 1, n)), np.empty((N + 1, n))
    U, FB = np.empty((N, n)), np.empty((N, n))
    p = [a.ctypes.data_as(_d) for a in (*ins, effort, Q, V, U, FB)]

    def call() -> np.ndarray:
        lib.ref_trial(handle, n, N, traj.dt, *p)
        return Q

    return call


def timed(repeat: int, calls: list) -> list[tuple[float, float]]:
    """(median CPU s, median wall s) of each call, the calls interleaved."""
    cpu: list[list[float]] = [[] for _ in calls]
    wall: list[list[float]] = [[] for _ in calls]
    for _ in range(repeat):
        for k, call in enumerate(calls):
            c0, w0 = time.thread_time(), time.perf_counter()
            call()
            cpu[k].append(time.thread_time() - c0)
            wall[k].append(time.perf_counter() - w0)
    return [(statistics.median(c), statistics.median(w)) for c, w in zip(cpu, wall, strict=True)]


def main() -> None:
    """Print the figures per robot."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    args = parser.parse_args()
    lib = compiled.library()
    if isinstance(lib, str):
        raise SystemExit(f"no compiled trial here: {lib}")
    with tempfile.TemporaryDirectory() as tmp:
        so = Path(tmp) / "reference_trial.so"
        seconds = build_reference(so)
        ref = load_reference(so)
        print(f"C++ loop built in {seconds:.0f} s; compiled trial: {lib.path.name}")
        print(f"one 2 s trial, dt 1 ms, RK4, pd-feedforward after 1 step; median of {args.repeat}")
        head = f"{'robot':<14}{'Python ms':>10}{'compiled ms':>12}{'C++ loop ms':>12}"
        tail = f"{'max |dq| comp-Py':>16}  {'max |dq| C++-Py':>15}"
        print(f"{head}{'Py/C++':>8}{'comp/C++':>9}  {tail}")
        for name in ("two_link_ch4", "panda"):
            plant, law, traj, _ = prepare(name)
            python = TrialSettings(compiled="off")
            fast = TrialSettings(compiled="on")
            calls = [
                lambda: run_trial(plant, law, traj, 2, python).q,  # noqa: B023
                lambda: run_trial(plant, law, traj, 2, fast).q,  # noqa: B023
                reference_call(ref, plant, law, traj),
            ]
            qs = [c() for c in calls]
            dq = float(np.abs(qs[1] - qs[0]).max())
            dq_ref = float(np.abs(qs[2] - qs[0]).max())
            both = timed(args.repeat, calls)
            for label, k in (("CPU", 0), ("wall", 1)):
                t = [x[k] for x in both]
                flag = "ok" if t[1] / t[2] <= TARGET else f"above {TARGET}"
                print(
                    f"{name + ' ' + label:<14}{1e3 * t[0]:>10.1f}{1e3 * t[1]:>12.2f}"
                    f"{1e3 * t[2]:>12.2f}{t[0] / t[2]:>8.1f}{t[1] / t[2]:>9.2f}  {dq:>16.1e}"
                    f"  {dq_ref:>15.1e}  {flag}"
                )


if __name__ == "__main__":
    main()
