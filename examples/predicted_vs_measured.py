"""The check's predicted per-trial contraction beside the measured e_{k+1} / e_k.

For each robot and law: ``replearn check``'s bound ||I - L G|| and radius rho(I - L G) on
the nominal model, then 10 trials on the true robot (model error 0.2) and the measured ratio
of successive RMS errors; for norm-optimal also its own prediction of each next trial (the
linear model e_k + G du along the last trial, on the fitted model).

    python examples/predicted_vs_measured.py [--robots two_link_ch4,panda] [--trials 10]
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

from replearn import learn, load_robot
from replearn.controllers import make_controller
from replearn.controllers.norm_optimal import NormOptimalRecord
from replearn.errors import ReplearnWarning
from replearn.motion.trajectory import default_motion
from replearn.plants import RigidPlant
from replearn.runs.check import check

LAWS = ("pd-feedforward", "arimoto-pd", "norm-optimal")


def rows(robot_name: str, trials: int) -> list[str]:
    """One line per law: predicted norm and radius, the measured ratios, the law's own."""
    robot = load_robot(robot_name)
    model = robot.nominal(0.2)
    tr = default_motion(robot)
    out = []
    for name in LAWS:
        result = check(RigidPlant(robot), make_controller(name), tr, model)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ReplearnWarning)
            h = learn(
                RigidPlant(robot), make_controller(name), tr, model, trials=trials,
                supervise=False, keep="all",
            )  # fmt: skip
        rms = np.array(h.series("rms_error"))
        ratios = rms[1:] / rms[:-1]
        line = (
            f"{robot_name:13s} {name:15s} predicted norm {result.norm:.4f} radius "
            f"{result.radius:.4f} ({result.verdict}); measured e(k+1)/e(k): "
            + " ".join(f"{r:.3g}" for r in ratios)
        )
        own = [
            t.record.predicted_rms_next / t.record.rms_this
            for t in h.trials[1:]
            if isinstance(t.record, NormOptimalRecord)
            and t.record.predicted_rms_next is not None
            and t.record.rms_this
        ]
        if own:
            line += "; its own prediction per update: " + " ".join(f"{r:.3g}" for r in own)
        out.append(line)
    return out


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="two_link_ch4,panda")
    parser.add_argument("--trials", type=int, default=10)
    args = parser.parse_args()
    for robot in args.robots.split(","):
        for line in rows(robot, args.trials):
            print(line, flush=True)


if __name__ == "__main__":
    main()
