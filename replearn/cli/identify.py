"""``replearn identify ROBOT --log LOG --out ROBOT_ID.urdf``: the URDF fitted to a robot's log.

The log (CSV or ROS 2 bag, :mod:`replearn.runs.logs`; its torques are the measured joint
torques) is fitted by :func:`replearn.analysis.identification.identify_log`, ROBOT's URDF as
the prior. Written: the URDF with the identified bodies and each joint's
``<dynamics damping friction>`` (:mod:`replearn.model.urdf_edit`), checked to load as a
robot, and beside it ``ROBOT_ID.json``: what a URDF cannot hold (the Coulomb term's
smoothing speed, each joint's armature), each joint's torque RMS on the held-out tail for
the identified model and the URDF's, and which parameters the log excited.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from replearn.errors import ReplearnError


def add_identify_parser(sub: Any, help: str) -> argparse.ArgumentParser:
    """The ``identify`` subcommand's parser (``help``: its line in ``replearn --help``)."""
    from replearn.analysis.identification import CUTOFF, HOLDOUT
    from replearn.runs.logs import DEFAULT_TOPIC

    p = sub.add_parser("identify", help=help)
    p.add_argument("robot", metavar="ROBOT", help="the robot: a URDF path or a robot's name")
    p.add_argument(
        "--log",
        required=True,
        metavar="LOG",
        help="CSV of t, q_NAME, dq_NAME (optional), u_NAME (measured torque) per joint, or a "
        "ROS 2 bag of sensor_msgs/JointState; times may be irregular",
    )
    p.add_argument("--out", required=True, metavar="ROBOT_ID.urdf", help="the identified URDF")
    p.add_argument("--topic", default=DEFAULT_TOPIC, help="the JointState topic of a bag")
    p.add_argument(
        "--holdout",
        type=float,
        default=HOLDOUT,
        help=f"fraction of the log, at its end, not fitted but judged on (default {HOLDOUT:g})",
    )
    p.add_argument(
        "--cutoff",
        type=float,
        default=CUTOFF,
        help=f"the smoothing's cutoff, Hz (default {CUTOFF:g})",
    )
    return p


def run_identify(args: argparse.Namespace) -> int:
    """``replearn identify``: fit, write the URDF and its side file, print the report."""
    from replearn.analysis.identification import identify_log
    from replearn.model.loading import load_robot
    from replearn.model.urdf_edit import locked_parts, rewritten_urdf
    from replearn.runs.logs import read_log
    from replearn.runs.outputs import check_output, write_atomically

    out = check_output(args.out, "--out", (".urdf",))
    assert out is not None
    side = out.with_suffix(".json")
    prior = load_robot(args.robot)
    source = Path(str(prior.source))
    inputs = {source.resolve(), Path(args.log).resolve()}
    if out.resolve() in inputs or side.resolve() in inputs:
        raise ReplearnError(f"--out {out}: that would overwrite an input; choose another name.")
    log = read_log(args.log, prior.joint_names, need=("u",), topic=args.topic)
    assert log.u is not None  # read_log's need
    found = identify_log(prior, log.t, log.q, log.dq, log.u, cutoff=args.cutoff,
                         holdout=args.holdout, fixed=locked_parts(source, prior))  # fmt: skip
    note = f"identified by replearn identify from {source.name} and the log {Path(args.log).name}"
    text = rewritten_urdf(source, prior, found.robot, found.damping, found.friction, note)
    _check_loads(text, out, found)
    record = {"urdf": str(out), "prior": str(source), "log": str(args.log), **found.record()}
    write_atomically(out, text)
    write_atomically(side, json.dumps(record, indent=2) + "\n")
    _report(found, out, side)
    return 0


def _check_loads(text: str, out: Path, found: Any) -> None:
    """Refuse to write a URDF that does not load as the identified robot."""
    from replearn.model.loading import load_robot

    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.stem}.", suffix=".urdf")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        loaded = load_robot(tmp)
    finally:
        Path(tmp).unlink(missing_ok=True)
    theta, fitted = loaded.parameters, found.robot.parameters
    same = np.allclose(theta, fitted, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(fitted).max()))
    friction = np.allclose(loaded.model.damping, found.damping) and np.allclose(
        loaded.model.friction, found.friction
    )
    if not (same and friction):
        raise ReplearnError(
            f"--out {out}: the URDF written would not load as the identified robot (its "
            "bodies or friction differ); nothing was written."
        )


def _report(found: Any, out: Path, side: Path) -> None:
    names = found.robot.joint_names
    width = max(len(n) for n in names)
    if found.samples[1]:
        where = (f"on the held-out tail (t >= {found.split:.3g} s, {found.samples[1]} samples; "
                 f"fitted on {found.samples[0]})")  # fmt: skip
        urdf, fitted = found.prior_heldout_rms, found.heldout_rms
    else:
        where = f"on the fitted log ({found.samples[0]} samples; nothing held out)"
        urdf, fitted = found.prior_fit_rms, found.fit_rms
    lines = [
        f"torque RMS {where}, N m:",
        f"  {'joint':<{width}}  {'URDF':>9}  {'identified':>10}  {'damping':>8}  {'friction':>8}"
        f"  {'armature':>8}",
    ]
    for j, name in enumerate(names):
        lines.append(
            f"  {name:<{width}}  {urdf[j]:9.4f}  {fitted[j]:10.4f}"
            f"  {found.damping[j]:8.4f}  {found.friction[j]:8.4f}  {found.armature[j]:8.4f}"
        )
    excited = int(np.sum(found.excited))
    moved = found.moved_unexcited()
    lines.append(
        f"excited: {excited} of {found.excited.size} parameters (the rest kept at the URDF's"
        + (f"; {len(moved)} of those moved with an excited combination or to keep a body "
           "physical" if moved else "")
        + f"; listed in {side})"
    )
    lines.append(f"wrote {out} and {side}")
    print("\n".join(lines), file=sys.stdout)
