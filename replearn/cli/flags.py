"""Value types of the command line's flags, shared by its subcommands."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from replearn.errors import ReplearnError


def positive_int(text: str) -> int:
    """A whole number >= 1 (``--trials``, ``--workers``), or argparse's one-line error."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1; got {value}")
    return value


def _field_type(f: dataclasses.Field) -> Any:
    """An argparse ``type`` that reads a RunConfig field's text and checks it right away."""
    from replearn.runs.config import RunConfig

    def read(text: str) -> Any:
        try:
            value = RunConfig.check_value(f.name, RunConfig.parse(f.name, text))
        except ReplearnError as exc:
            raise argparse.ArgumentTypeError(str(exc).rstrip(".")) from None
        return value

    read.__name__ = f.metadata["kind"]
    return read


def _nonempty(what: str) -> Any:
    def read(text: str) -> str:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"{what} is empty")
        return text

    read.__name__ = what
    return read


def _default_text(f: dataclasses.Field) -> str:
    m = f.metadata
    if f.default is None:
        return m.get("auto") or "none"
    if isinstance(f.default, bool):
        return "on" if f.default else "off"
    return f"{f.default:g}" if isinstance(f.default, float) else str(f.default)


def add_field_option(p: argparse.ArgumentParser, name: str) -> None:
    """RunConfig field ``name`` as the flag ``--NAME`` (its option's help, unit, check).

    The flag's value is read and checked as the field's; not given, it is not set on the
    namespace (``argparse.SUPPRESS``), so a ``--config`` file's value stands.
    """
    from replearn.runs.config import RunConfig

    f = next(f for f in dataclasses.fields(RunConfig) if f.name == name)
    m = f.metadata
    unit = f" ({m['unit']})" if m["unit"] else ""
    choices = f"; one of {', '.join(m['choices'])}" if m["choices"] else ""
    aliases = ["--plant"] if f.name == "simulator" else []  # --plant mujoco
    p.add_argument(
        f"--{f.name.replace('_', '-')}",
        *aliases,
        default=argparse.SUPPRESS,
        type=_nonempty(f"--{f.name}") if m["kind"] == "word" else _field_type(f),
        metavar=f.name.upper(),
        help=f"{m['help']}{unit}{choices} (default: {_default_text(f)})",
    )
