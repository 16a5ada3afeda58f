"""Training the ch. 7 network: the thesis's modified algorithm against its baselines and sklearn.

Inverse-dynamics data of the thesis's two-link arm (``two_link_ch8``) and of the Panda, two
data sets each:

- ``trial``: the samples of one teacher trial of ch. 8 (computed torque (8.8) on the nominal
  model, 2 s at 1 ms: 2000 samples), inputs (measured q, q', desired q''), target the torque
  applied: what ``replearn.controllers.neural`` trains on. Held out: the teacher trial of
  another motion (the same path at 0.8 times the speed, so other velocities and
  accelerations).
- ``box``: 2000 states (q, q', q'') drawn uniformly over a box that holds the motion (its
  range of q widened by 10 % each side, |q'| and |q''| up to 1.5 times the motion's peak),
  target the true robot's inverse dynamics (RNEA). Held out: 2000 other draws from the box.
  This is the "general learning" that section 8.2 calls unsolved.

Methods, all from the same layer sizes (3 dof, 25, 35, dof), sigmoid hidden layers, linear
output, standardised inputs and targets:

- ``modified``: the thesis's algorithm, section 7.3 (``replearn.nn``, its defaults);
- ``backprop``: per-sample back-propagation (7.5); ``momentum``: with momentum (7.19);
- ``sk-lbfgs``, ``sk-adam``: scikit-learn's MLPRegressor (activation 'logistic',
  alpha = 0, otherwise its defaults) on StandardScaler'd data. Adam runs one epoch per
  ``partial_fit``. L-BFGS has no per-iteration hook: it is fitted from scratch with
  max_iter = 10, 20, 40, ... up to the budget, and a target counts as reached at the first
  such fit that reaches it (its iterations and its own time); an L-BFGS iteration is one
  full-batch gradient (plus line-search evaluations), counted here as an epoch.

Figures: the normalised training MSE (MSE over the training targets' variance, averaged over
the joints; 1 is as good as the mean), the epochs and wall time to reach each target, the
final training NMSE after the budget, and the held-out NMSE (normalised by the same training
variance). For replearn's trainers and Adam the time to a target is the run's time up to that
epoch (replearn's: epochs times the run's mean epoch time, which includes the per-epoch error
evaluation all methods here do). Everything runs in one process, one method after the
other, on the same data.

    /tmp/venv/bin/python benchmarks/bench_nn_training.py [--epochs 150] [--samples 2000]
        [--robots two_link_ch8 panda] [--methods modified backprop momentum sk-lbfgs sk-adam]

Needs scikit-learn (the project's ``bench`` extra).
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from replearn.controllers.base import Task
from replearn.controllers.computed_torque import ComputedTorque
from replearn.controllers.neural import DEFAULT_BANDWIDTH, THESIS_HIDDEN, network_inputs
from replearn.model.loading import load_robot
from replearn.model.robot import Robot
from replearn.motion.trajectory import Trajectory, default_motion, from_functions, thesis_trajectory
from replearn.nn import Network, train
from replearn.plants.rigid import RigidPlant
from replearn.runs.simulate import run_trial

TARGETS = (1e-2, 1e-3)
SEED = 0


@dataclass
class DataSet:
    """Training and held-out inputs/targets of one robot."""

    name: str
    X: np.ndarray
    Y: np.ndarray
    X_test: np.ndarray
    Y_test: np.ndarray


@dataclass
class Result:
    """One method on one data set."""

    method: str
    reached: dict[float, tuple[int, float] | None]  # target -> (epochs, seconds) or None
    epochs: int
    seconds: float
    final: float
    held_out: float


def nmse(pred: np.ndarray, Y: np.ndarray, var: np.ndarray) -> float:
    """Mean over joints of MSE / var (var: the training targets' variance per joint)."""
    return float(np.mean(np.mean((pred - Y) ** 2, axis=0) / var))


# --- data ------------------------------------------------------------------------------------


def arm(name: str) -> tuple[Robot, Robot, Callable[[float], Trajectory]]:
    """True robot, model, and the motion at a speed factor (1 = the case's own)."""
    true = load_robot(name)
    if name == "two_link_ch8":
        model = load_robot("two_link_ch8_nominal")
        base = thesis_trajectory("ch8")

        def motion(speed: float) -> Trajectory:
            if speed == 1.0:
                return base

            # (8.11) at another speed: q(s t) over 2 / s seconds, the same path.
            def q(t):
                s = speed * t
                return np.column_stack([0.5 * s**2 + 2 * np.sin(2.5 * s), s + np.sin(5 * s)])

            def v(t):
                s = speed * t
                return speed * np.column_stack([s + 5 * np.cos(2.5 * s), 1 + 5 * np.cos(5 * s)])

            def a(t):
                s = speed * t
                return speed**2 * np.column_stack([1 - 12.5 * np.sin(2.5 * s), -25 * np.sin(5 * s)])

            return from_functions(q, v, a, base.duration / speed, base.dt, f"ch8 x{speed:g}")

    else:
        model = true.nominal(0.2)

        def motion(speed: float) -> Trajectory:
            return default_motion(true, 2.0 / speed)

    return true, model, motion


def teacher_trial(true: Robot, model: Robot, traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """(measured q, q', desired q'') -> u of a computed-torque trial on the model."""
    law = ComputedTorque(bandwidth=DEFAULT_BANDWIDTH)
    law.reset(Task(traj, model))
    trial = run_trial(RigidPlant(true), law, traj)
    n = trial.u.shape[0]
    return network_inputs(trial.q_measured[:n], trial.v_measured[:n], traj.a[:n]), trial.u


def box_samples(true: Robot, traj: Trajectory, n: int, rng: np.random.Generator):
    """n states uniform over a box around the motion, with the true inverse dynamics."""
    lo, hi = traj.q.min(0), traj.q.max(0)
    lo, hi = lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo)
    vmax, amax = 1.5 * np.abs(traj.v).max(0), 1.5 * np.abs(traj.a).max(0)
    q = rng.uniform(lo, hi, size=(n, true.dof))
    v = rng.uniform(-vmax, vmax, size=(n, true.dof))
    a = rng.uniform(-amax, amax, size=(n, true.dof))
    Y = np.array([true.inverse_dynamics(q[i], v[i], a[i]) for i in range(n)])
    return network_inputs(q, v, a), Y


def data_sets(name: str, samples: int) -> list[DataSet]:
    """The ``trial`` and ``box`` data sets of one robot."""
    true, model, motion = arm(name)
    X, Y = teacher_trial(true, model, motion(1.0))
    Xt, Yt = teacher_trial(true, model, motion(0.8))
    stride = max(1, len(X) // samples)
    rng = np.random.default_rng(SEED)
    Xb, Yb = box_samples(true, motion(1.0), samples, rng)
    Xbt, Ybt = box_samples(true, motion(1.0), samples, rng)
    return [
        DataSet(f"{name} trial", X[::stride], Y[::stride], Xt, Yt),
        DataSet(f"{name} box", Xb, Yb, Xbt, Ybt),
    ]


# --- methods ---------------------------------------------------------------------------------


def ours(method: str, d: DataSet, budget: int) -> Result:
    """A replearn trainer with its defaults, epoch by epoch up to ``budget``."""
    sizes = (d.X.shape[1], *THESIS_HIDDEN, d.Y.shape[1])
    net = Network(sizes, seed=SEED)
    report = train(net, d.X, d.Y, method=method, epochs=budget, seed=SEED)
    per_epoch = report.seconds / max(report.epochs, 1)
    reached = {}
    for target in TARGETS:
        hit = next((k for k, e in enumerate(report.history, 1) if e <= target), None)
        reached[target] = None if hit is None else (hit, hit * per_epoch)
    var = d.Y.var(axis=0)
    return Result(
        method,
        reached,
        report.epochs,
        report.seconds,
        report.final_mse,
        nmse(net.predict(d.X_test), d.Y_test, var),
    )


def sklearn_adam(d: DataSet, budget: int) -> Result:
    """MLPRegressor (Adam), one epoch per partial_fit."""
    from sklearn.neural_network import MLPRegressor
    from sklearn.preprocessing import StandardScaler

    sx, sy = StandardScaler().fit(d.X), StandardScaler().fit(d.Y)
    Xs, Ys = sx.transform(d.X), sy.transform(d.Y)
    net = MLPRegressor(
        hidden_layer_sizes=THESIS_HIDDEN,
        activation="logistic",
        solver="adam",
        alpha=0.0,
        random_state=SEED,
    )
    reached: dict[float, tuple[int, float] | None] = dict.fromkeys(TARGETS)
    start = time.perf_counter()
    err = np.inf
    for epoch in range(1, budget + 1):
        net.partial_fit(Xs, Ys)
        err = float(np.mean((net.predict(Xs).reshape(Ys.shape) - Ys) ** 2))
        for target in TARGETS:
            if reached[target] is None and err <= target:
                reached[target] = (epoch, time.perf_counter() - start)
    seconds = time.perf_counter() - start
    pred = sy.inverse_transform(net.predict(sx.transform(d.X_test)).reshape(d.Y_test.shape))
    return Result("sk-adam", reached, budget, seconds, err, nmse(pred, d.Y_test, d.Y.var(0)))


def sklearn_lbfgs(d: DataSet, budget: int) -> Result:
    """MLPRegressor (L-BFGS), refitted from scratch with max_iter 10, 20, 40, ..., budget."""
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.neural_network import MLPRegressor
    from sklearn.preprocessing import StandardScaler

    sx, sy = StandardScaler().fit(d.X), StandardScaler().fit(d.Y)
    Xs, Ys = sx.transform(d.X), sy.transform(d.Y)
    ladder = [m for m in (10, 20, 40, 80, 160, 320, 640, 1280) if m < budget] + [budget]
    reached: dict[float, tuple[int, float] | None] = dict.fromkeys(TARGETS)
    for max_iter in ladder:
        net = MLPRegressor(
            hidden_layer_sizes=THESIS_HIDDEN,
            activation="logistic",
            solver="lbfgs",
            alpha=0.0,
            max_iter=max_iter,
            random_state=SEED,
        )
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            net.fit(Xs, Ys)
        seconds = time.perf_counter() - start
        err = float(np.mean((net.predict(Xs).reshape(Ys.shape) - Ys) ** 2))
        for target in TARGETS:
            if reached[target] is None and err <= target:
                reached[target] = (net.n_iter_, seconds)
    pred = sy.inverse_transform(net.predict(sx.transform(d.X_test)).reshape(d.Y_test.shape))
    return Result("sk-lbfgs", reached, net.n_iter_, seconds, err, nmse(pred, d.Y_test, d.Y.var(0)))


METHODS: dict[str, Callable[[DataSet, int], Result]] = {
    "modified": lambda d, b: ours("modified", d, b),
    "backprop": lambda d, b: ours("backprop", d, b),
    "momentum": lambda d, b: ours("momentum", d, b),
    "sk-lbfgs": sklearn_lbfgs,
    "sk-adam": sklearn_adam,
}


# --- table -----------------------------------------------------------------------------------


def table(rows: list[tuple[str, Result]]) -> str:
    """Markdown table of the results."""
    head = ["data", "method"]
    for t in TARGETS:
        head += [f"ep to {t:.0e}", f"s to {t:.0e}"]
    head += ["epochs", "s total", "s/epoch", "final NMSE", "held-out NMSE"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for data, r in rows:
        cells = [data, r.method]
        for t in TARGETS:
            hit = r.reached[t]
            cells += ["-", "-"] if hit is None else [str(hit[0]), f"{hit[1]:.2f}"]
        cells += [
            str(r.epochs),
            f"{r.seconds:.2f}",
            f"{r.seconds / max(r.epochs, 1):.4f}",
            f"{r.final:.2e}",
            f"{r.held_out:.2e}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    """Run every method on every data set and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=150, help="budget per method")
    parser.add_argument("--samples", type=int, default=2000, help="training samples")
    parser.add_argument("--robots", nargs="+", default=["two_link_ch8", "panda"])
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    args = parser.parse_args()
    rows = []
    for name in args.robots:
        for d in data_sets(name, args.samples):
            print(f"{d.name}: {len(d.X)} training, {len(d.X_test)} held-out samples", flush=True)
            for method in args.methods:
                r = METHODS[method](d, args.epochs)
                print(f"  {method}: {r.epochs} epochs, {r.seconds:.1f} s", flush=True)
                rows.append((d.name, r))
    print()
    print(
        f"targets: normalised training MSE {', '.join(f'{t:g}' for t in TARGETS)}; "
        f"budget {args.epochs} epochs (L-BFGS: iterations)"
    )
    print(table(rows))


if __name__ == "__main__":
    main()
