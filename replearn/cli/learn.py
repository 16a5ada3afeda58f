"""``replearn learn``: one trial measured elsewhere (a log) and a memory -> the next feedforward."""

from __future__ import annotations

import argparse
import sys
from typing import Any

#: the unit of a command for the unit of the joints' coordinates.
EFFORT = {"rad": "N m", "m": "N", "rad|m": "N m|N"}


def add_learn_parser(sub: Any, help: str) -> argparse.ArgumentParser:
    """The ``learn`` subcommand's parser (``help``: its line in ``replearn --help``)."""
    from replearn.cli.flags import add_field_option
    from replearn.runs.logs import DEFAULT_TOPIC

    p = sub.add_parser("learn", help=help)
    p.add_argument("--config", required=True, metavar="RUN", help="the run (.toml or .json)")
    p.add_argument(
        "--trial",
        metavar="LOG",
        help="the measured trial: a CSV of t, q_NAME, dq_NAME, u_NAME per joint (force_K where "
        "one is measured), or a ROS 2 bag (sqlite3 or MCAP) of sensor_msgs/JointState; none: "
        "write the first trial's feedforward",
    )
    p.add_argument(
        "--topic",
        default=DEFAULT_TOPIC,
        help=f"the JointState topic of a bag (default {DEFAULT_TOPIC}); effort is the command",
    )
    p.add_argument("--memory", metavar="MEM.npz", help="the law's memory before this trial")
    # the run description's own options (help, unit and check declared once, in RunConfig)
    add_field_option(p, "known_delay")
    add_field_option(p, "supervise")
    p.add_argument("--out", metavar="NEXT.csv", help="the next trial's feedforward (CSV)")
    p.add_argument(
        "--save-memory",
        metavar="MEM2.npz",
        help="the memory after this trial, with the supervisor's record of the rounds",
    )
    return p


def run_learn(args: argparse.Namespace) -> int:
    """``replearn learn``: replay the log through the law, learn, write what comes next."""
    from replearn.runs.config import load_config
    from replearn.runs.offline import (
        learn_round,
        prepared_law,
        read_trial,
        round_supervisor,
        write_next,
    )
    from replearn.runs.outputs import check_output, refuse_clashes

    config = load_config(args.config)
    if args.memory is not None:
        config = config.with_changes(memory=args.memory)
    given = {k: getattr(args, k) for k in ("known_delay", "supervise") if hasattr(args, k)}
    if given:
        config = config.with_changes(**given)
    outputs = {"--out": args.out, "--save-memory": args.save_memory}
    inputs = {"--config": args.config, "--trial": args.trial, **config.input_files()}
    refuse_clashes(outputs, inputs)
    check_output(args.out, "--out", (".csv",))
    check_output(args.save_memory, "--save-memory", (".npz",))
    law, robot, reference, done = prepared_law(config)
    supervisor = round_supervisor(config, law, reference.trajectory.steps, config.supervise)
    index = done + 1
    if args.trial is not None:
        trial = read_trial(args.trial, law, robot, reference, index, topic=args.topic)
        learnt = learn_round(law, trial, supervisor)
        m = trial.metrics()
        scale = supervisor.gain_scale if supervisor.act else 1.0
        best = supervisor.best_trial
        done_with = (
            f"learnt by {law.name}" + (f" at {scale:.3g} of its learning gain" if scale < 1 else "")
            if learnt
            else f"not learnt from: the next trial replays trial {best}'s memory"
            + ("" if supervisor.learning else f" ({law.name} no longer learns)")
        )
        print(
            f"trial {index} from {args.trial}: RMS error {m['rms_error']:.6e} "
            f"{robot.position_unit}, max {m['max_abs_error']:.6e} {robot.position_unit}; "
            + done_with,
            file=sys.stderr,
        )
        index += 1
    record = supervisor.record() if law.keeps_memory else None
    write_next(law, robot, reference, config, index, args.out, args.save_memory, record)
    wrote = [
        f"{path} ({what})"
        for path, what in (
            (args.out, f"the feedforward of trial {index}, {reference.trajectory.steps} "
             f"samples x {robot.dof} joints, {EFFORT[robot.position_unit]}"),
            (args.save_memory, f"{law.name}'s memory after trial {index - 1}"
             + (" and the supervisor's record" if record is not None else "")),
        )
        if path
    ]
    print(
        f"wrote {', '.join(wrote)}."
        if wrote
        else "nothing written: give --out NEXT.csv (the next feedforward) and/or --save-memory "
        "MEM2.npz (the memory)."
    )
    return 0
