"""`replearn identify` on a real Panda's log, beside the model published with that log.

The data: C. Gaz, M. Cognetti, A. Oliva, P. Robuffo Giordano, A. De Luca, "Dynamic
Identification of the Franka Emika Panda Robot With Retrieval of Feasible Parameters Using
Penalty-Based Optimization", IEEE RA-L 4(4), 2019; repository
github.com/marcocognetti/FrankaEmikaPandaDynModel (GPL-3.0, so not copied here), folder
matlab/data/Exciting_Traj/Trajectory_1/rbt_log: one exciting trajectory (a 5-harmonic
Fourier series, supplementary material Table II) on a real Panda without a hand, 20544
samples over 21 s at irregular times (0.7 to 8.8 ms apart): exciting_traj_time.txt (s),
and exciting_traj_{positions,velocity,torques}.txt (rad, rad/s, N m; 7 values a sample,
the measured joint torques).

The published model: the paper's feasible parameters p_hat (supplementary Tables VIII and
IX: mass, centre of mass and inertia about it, in each link's frame, which are the Panda
URDF's link frames) and its friction tau_f = phi1 / (1 + exp(-phi2 (q' + phi3))) -
phi1 / (1 + exp(-phi2 phi3)) (Table I). Its torque is smoothed as the measured one is, so
that both models are judged on the same held-out samples in the same way.

The prior is example-robot-data's Panda, which carries the hand (link 7's body 1.50 kg; the
log's robot had none).

Run:  python benchmarks/identify_panda_gaz.py PATH [--out DIR]
(PATH: the repository's checkout, or its rbt_log folder.)
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from replearn import load_robot
from replearn.analysis.identification import CUTOFF, HOLDOUT, linear_model, smooth
from replearn.cli import main as replearn_main

RBT_LOG = Path("matlab/data/Exciting_Traj/Trajectory_1/rbt_log")

#: p_hat per link 1..7: mass (kg), centre of mass (m), inertia about it (kg m^2:
#: xx, xy, xz, yy, yz, zz). Link 1's c_z does not enter the dynamics (the paper's "*").
P_HAT = [
    (4.970684, (3.875e-03, 2.081e-03, -0.04762),
     (7.0337e-01, -1.3900e-04, 6.7720e-03, 7.0661e-01, 1.9169e-02, 9.1170e-03)),
    (0.646926, (-3.141e-03, -2.872e-02, 3.495e-03),
     (7.9620e-03, -3.9250e-03, 1.0254e-02, 2.8110e-02, 7.0400e-04, 2.5995e-02)),
    (3.228604, (2.7518e-02, 3.9252e-02, -6.6502e-02),
     (3.7242e-02, -4.7610e-03, -1.1396e-02, 3.6155e-02, -1.2805e-02, 1.0830e-02)),
    (3.587895, (-5.317e-02, 1.04419e-01, 2.7454e-02),
     (2.5853e-02, 7.7960e-03, -1.3320e-03, 1.9552e-02, 8.6410e-03, 2.8323e-02)),
    (1.225946, (-1.1953e-02, 4.1065e-02, -3.8437e-02),
     (3.5549e-02, -2.1170e-03, -4.0370e-03, 2.9474e-02, 2.2900e-04, 8.6270e-03)),
    (1.666555, (6.0149e-02, -1.4117e-02, -1.0517e-02),
     (1.9640e-03, 1.0900e-04, -1.1580e-03, 4.3540e-03, 3.4100e-04, 5.4330e-03)),
    (7.35522e-01, (1.0517e-02, -4.252e-03, 6.1597e-02),
     (1.2516e-02, -4.2800e-04, -1.1960e-03, 1.0027e-02, -7.4100e-04, 4.8150e-03)),
]  # fmt: skip
#: Table I: phi1 (N m), phi2 (s/rad), phi3 (rad/s) per joint.
PHI = np.array([
    [5.4615e-01, 0.87224, 6.4068e-01, 1.2794e+00, 8.3904e-01, 3.0301e-01, 5.6489e-01],
    [5.1181e+00, 9.0657e+00, 1.0136e+01, 5.5903e+00, 8.3469e+00, 1.7133e+01, 1.0336e+01],
    [3.9533e-02, 2.5882e-02, -4.6070e-02, 3.6194e-02, 2.6226e-02, -2.1047e-02, 3.5526e-03],
])  # fmt: skip


def read(path: Path) -> tuple[np.ndarray, ...]:
    """(t, q, q', u) of the log."""
    folder = path / RBT_LOG if (path / RBT_LOG).is_dir() else path
    load = lambda name: np.loadtxt(folder / f"exciting_traj_{name}.txt")  # noqa: E731
    t = load("time")
    return t, *(load(k).reshape(t.size, 7) for k in ("positions", "velocity", "torques"))


def published(panda):
    """The Panda's kinematics with the paper's p_hat."""
    model = pin.Model(panda.model)
    for j, (m, c, (xx, xy, xz, yy, yz, zz)) in enumerate(P_HAT, start=1):
        inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        model.inertias[j] = pin.Inertia(m, np.array(c), inertia)
    return panda.copy_with(model, "panda (Gaz et al. 2019)")


def friction(v: np.ndarray) -> np.ndarray:
    """The paper's friction torque, N m (Table I's sigmoid)."""
    phi1, phi2, phi3 = PHI
    return phi1 / (1 + np.exp(-phi2 * (v + phi3))) - phi1 / (1 + np.exp(-phi2 * phi3))


def main(argv: list[str] | None = None) -> dict:
    """Identify, compare on the held-out tail, print the table; the figures as a dict."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("path", type=Path)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="gaz_"))
    out.mkdir(parents=True, exist_ok=True)
    t, q, v, u = read(args.path)
    panda = load_robot("panda")
    names = panda.joint_names
    log = out / "panda_gaz_trajectory_1.csv"
    head = ",".join(["t"] + [f"{p}_{n}" for p in ("q", "dq", "u") for n in names])
    np.savetxt(log, np.column_stack([t, q, v, u]), delimiter=",", header=head, comments="",
               fmt="%.9g")  # fmt: skip
    urdf = out / "panda_identified.urdf"
    start = time.perf_counter()
    code = replearn_main(["identify", "panda", "--log", str(log), "--out", str(urdf)])
    elapsed = time.perf_counter() - start
    if code:
        raise SystemExit(code)
    side = json.loads(urdf.with_suffix(".json").read_text())
    split = side["heldout_from_s"]
    # the published model, judged on the same smoothed held-out samples
    s = smooth(t, q, v, u, CUTOFF)
    tail = s.t >= split
    A, b = linear_model(panda, s.part(tail))
    theta = published(panda).parameters
    smoothed_friction = smooth(t, q, v, friction(v), CUTOFF).u[tail]
    model = (A[:, : theta.size] @ theta).reshape(-1, 7) + smoothed_friction
    gaz = np.sqrt(np.mean((model - b.reshape(-1, 7)) ** 2, axis=0))
    rows = side["joints"]
    ident = np.array([rows[n]["heldout_rms_identified"] for n in names])
    urdf_rms = np.array([rows[n]["heldout_rms_urdf"] for n in names])
    print(f"\nheld-out tail: t >= {split:.2f} s ({HOLDOUT:.0%} of the log), torque RMS, N m")
    print(f"{'joint':<14}{'URDF prior':>11}{'identified':>11}{'Gaz 2019':>10}")
    for j, n in enumerate(names):
        print(f"{n:<14}{urdf_rms[j]:11.3f}{ident[j]:11.3f}{gaz[j]:10.3f}")
    total = [float(np.sqrt(np.mean(x**2))) for x in (urdf_rms, ident, gaz)]
    print(f"{'all joints':<14}{total[0]:11.3f}{total[1]:11.3f}{total[2]:10.3f}")
    print(f"identify took {elapsed:.1f} s; wrote {urdf}")
    return {"identified": ident, "published": gaz, "urdf": urdf_rms, "seconds": elapsed}


if __name__ == "__main__":
    main(sys.argv[1:])
