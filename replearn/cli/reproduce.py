"""``replearn reproduce``: a thesis case study, its claims beside what was measured."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from replearn.cli.progress import ProgressBar, show_outputs
from replearn.errors import ReplearnError
from replearn.runs.outputs import check_output, refuse_clashes


def reproduce_command(args: argparse.Namespace) -> int:
    """``replearn reproduce chN``: run a thesis case, print its claims beside the figures."""
    from replearn.cases import case

    robot_file = args.robot if args.robot and Path(args.robot).is_file() else None
    refuse_clashes(
        {"--json": args.json, "--plot": args.plot, "--html": args.html}, {"--robot": robot_file}
    )
    json_path = check_output(args.json, "--json")
    check_output(args.plot, "--plot", (".png", ".svg"))
    check_output(args.html, "--html", (".html",))
    kwargs: dict[str, Any] = {}
    if args.robot is not None:
        if not args.robot.strip():
            raise ReplearnError("--robot is empty; give a robot name or a URDF path.")
        kwargs["robot"] = args.robot
    if args.trials is not None:
        kwargs["trials"] = args.trials
    with ProgressBar(args.case, args.quiet, numbered=True) as progress:
        result = case(args.case)(progress=progress, **kwargs)
    print(result.report())
    if json_path is not None:
        result.write_json(json_path)
    show_outputs(result, args)
    return 0
