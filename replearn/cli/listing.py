"""``replearn robots``, ``controllers`` and ``equations``: what can be loaded and run, and where."""

from __future__ import annotations

import argparse


def robots_command() -> int:
    """``replearn robots``: the thesis arms, example-robot-data's arms, and files."""
    from replearn.model.loading import ARMS, shipped_robots
    from replearn.model.planar_arm import THESIS_ARMS

    print("thesis arms (shipped with replearn):")
    for name in shipped_robots():
        note = THESIS_ARMS[name].note if name in THESIS_ARMS else ""
        print(f"  {name:<24} {note}")
    print("example-robot-data arms:")
    for name in ARMS:
        print(f"  {name}")
    print("or any URDF file path (a serial arm; a floating root is fixed to the world).")
    return 0


def controllers_command(args: argparse.Namespace) -> int:
    """``replearn controllers [NAME] [--plants]``: the laws, one law's options, the matrix."""
    from replearn.controllers import controller_classes
    from replearn.controllers.matrix import plant_matrix

    classes = controller_classes()
    if args.plants:
        print(plant_matrix())
        return 0
    if args.name is None:
        for name, cls in classes.items():
            print(f"{name:<22} {cls.summary}")
        return 0
    from replearn.controllers.registry import controller_class

    cls = controller_class(args.name)
    print(f"{cls.name}: {cls.summary}")
    if cls.equations:
        print(f"equations: {' '.join(cls.equations)}")
    from replearn.controllers.matrix import cell
    from replearn.scenarios import KINDS

    # where it runs, as `replearn controllers --plants` says: natively, in an adapter, or not
    print("plants: " + "; ".join(f"{k} {cell(cls.name, kind.plant)}" for k, kind in KINDS.items()))
    rows = cls.Options.describe()
    if not rows:
        print("options: none")
        return 0
    print("options (--gain NAME=VALUE):")
    for r in rows:
        unit = f" [{r.unit}]" if r.unit else ""
        eq = f" {r.equation}" if r.equation else ""
        print(f"  {r.name:<20} {r.kind:<14} default {r.default}{unit}{eq}  {r.help}")
    return 0


def equations_command(args: argparse.Namespace) -> int:
    """``replearn equations [NUMBER ...] [--markdown]``: where the code implements each one."""
    from replearn.equations import build_index, lookup_lines

    if args.markdown:
        print(build_index().markdown(), end="")
        return 0
    print("\n".join(lookup_lines(args.query)))
    return 0
