"""Options declared once: a frozen dataclass per law (or per part), with units, defaults, checks.

A field is made by one of :func:`number`, :func:`integer`, :func:`integers`, :func:`joints`,
:func:`switch` or :func:`word`; each records its unit, its help text, the thesis equation it
belongs to and its bounds in the field's metadata. :class:`Options` checks every field in
``__post_init__`` (so a bad value is refused where it is made, from Python or from
``--gain``), reads command-line text by the field's kind (:meth:`Options.parse`) and
describes itself for ``replearn controllers NAME`` (:meth:`Options.describe`).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

from replearn.errors import ReplearnError

#: a gain per joint: one value for every joint, or one value each.
Gain = float | tuple[float, ...]

_TRUE = ("on", "true", "yes", "1")
_FALSE = ("off", "false", "no", "0")


def _field(
    kind: str,
    default: Any,
    *,
    unit: str = "",
    help: str = "",
    equation: str = "",
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    choices: Sequence[str] = (),
    auto: str = "",
) -> Any:
    meta = {
        "kind": kind,
        "unit": unit,
        "help": help,
        "equation": equation,
        "low": low,
        "high": high,
        "low_open": low_open,
        "high_open": high_open,
        "choices": tuple(choices),
        "auto": auto,
    }
    return dataclasses.field(default=default, metadata=meta)


def number(
    default: float | None,
    *,
    unit: str = "",
    help: str = "",
    equation: str = "",
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    auto: str = "",
) -> Any:
    """A real number (finite), within [low, high] (``low_open``/``high_open``: excluded).

    ``default=None`` means "chosen by the law" and ``auto`` says how.
    """
    return _field(
        "number",
        default,
        unit=unit,
        help=help,
        equation=equation,
        low=low,
        high=high,
        low_open=low_open,
        high_open=high_open,
        auto=auto,
    )


def integer(
    default: int | None,
    *,
    unit: str = "",
    help: str = "",
    equation: str = "",
    low: int | None = None,
    high: int | None = None,
    auto: str = "",
) -> Any:
    """A whole number within [low, high]."""
    return _field(
        "integer", default, unit=unit, help=help, equation=equation, low=low, high=high, auto=auto
    )


def joints(
    default: Gain | None,
    *,
    unit: str = "",
    help: str = "",
    equation: str = "",
    low: float | None = 0.0,
    high: float | None = None,
    low_open: bool = True,
    auto: str = "",
) -> Any:
    """A gain per joint: one number for all joints or one each; by default > 0.

    Its length is checked against the robot's dof when the law is reset
    (:func:`replearn.model.gains.per_joint`).
    """
    return _field(
        "joints",
        default,
        unit=unit,
        help=help,
        equation=equation,
        low=low,
        high=high,
        low_open=low_open,
        auto=auto,
    )


def integers(
    default: tuple[int, ...],
    *,
    unit: str = "",
    help: str = "",
    equation: str = "",
    low: int | None = None,
    high: int | None = None,
) -> Any:
    """One or more whole numbers (e.g. layer widths "25,35"), kept as a tuple of ints."""
    return _field("integers", default, unit=unit, help=help, equation=equation, low=low, high=high)


def switch(default: bool, *, help: str = "", equation: str = "") -> Any:
    """On or off: from Python a bool, from the command line on/off, true/false, yes/no, 1/0."""
    return _field("switch", default, help=help, equation=equation)


def word(
    default: str | None,
    choices: Sequence[str] = (),
    *,
    help: str = "",
    equation: str = "",
    auto: str = "",
) -> Any:
    """One of ``choices`` (any text where ``choices`` is empty)."""
    return _field("word", default, help=help, equation=equation, choices=choices, auto=auto)


class OptionDoc(NamedTuple):
    """One row of ``replearn controllers NAME``."""

    name: str
    kind: str
    default: str
    unit: str
    equation: str
    help: str


def _words(values: Sequence[str]) -> str:
    return ", ".join(f"'{v}'" for v in values)


class _OptionsType(type):
    """Options made with a name that is not one of their fields: a one-line ReplearnError.

    Not a TypeError, and with the closest name (``RunConfig(trails=3)``: did you mean 'trials').
    """

    def __call__(cls, *args: Any, **kwargs: Any) -> Any:
        if kwargs:
            names = [f.name for f in dataclasses.fields(cls) if f.init]  # type: ignore[arg-type]
            for name in kwargs:
                if name not in names:
                    near = difflib.get_close_matches(str(name), names, n=1)
                    hint = f" Did you mean '{near[0]}'?" if near else ""
                    owner = getattr(cls, "owner", cls.__name__)
                    raise ReplearnError(
                        f"{owner}: no option '{name}'.{hint} It takes {', '.join(names)}."
                    )
        return super().__call__(*args, **kwargs)


@dataclass(frozen=True)
class Options(metaclass=_OptionsType):
    """Base of every options dataclass: checks on construction, text parsing, description.

    Subclasses declare fields with :func:`number`, :func:`joints`, ... and may override
    :meth:`check` for conditions between fields (it runs after the per-field checks).
    """

    #: who these options belong to, for the messages ("controller 'pd'").
    owner: ClassVar[str] = "options"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if "kind" not in f.metadata:
                continue
            value = _checked(self.owner, f, getattr(self, f.name))
            object.__setattr__(self, f.name, value)
        self.check()

    def check(self) -> None:
        """Conditions between fields; raise ReplearnError when one fails."""

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The option names, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls) if "kind" in f.metadata)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Options:
        """Options from a mapping of names (``-`` read as ``_``) to values or command-line text.

        Raises:
            ReplearnError: an unknown name (with the close ones and every option), or a bad
                value (what is wrong and what it takes).
        """
        known = cls.names()
        given: dict[str, Any] = {}
        for raw, value in values.items():
            name = str(raw).strip().replace("-", "_")
            if name not in known:
                close = difflib.get_close_matches(name, known, n=2)
                hint = f" Did you mean {' or '.join(close)}?" if close else ""
                raise ReplearnError(
                    f"{cls.owner} has no option '{raw}'.{hint} It takes: "
                    f"{', '.join(known) or 'nothing'} (`replearn controllers NAME` lists them)."
                )
            given[name] = value
        return cls(**given)

    @classmethod
    def parse(cls, name: str, text: str) -> Any:
        """The value of option ``name`` from command-line text, by the field's kind."""
        f = {f.name: f for f in dataclasses.fields(cls)}[name]
        return _from_text(cls.owner, f, text)

    @classmethod
    def check_value(cls, name: str, value: Any) -> Any:
        """Option ``name``'s value checked on its own (text read by kind), normalised."""
        f = {f.name: f for f in dataclasses.fields(cls)}[name]
        return _checked(cls.owner, f, value)

    def replace(self, **changes: Any) -> Options:
        """A copy with some options changed (checked again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Name -> value, JSON-able (per-joint tuples as lists)."""
        out: dict[str, Any] = {}
        for name in self.names():
            value = getattr(self, name)
            out[name] = list(value) if isinstance(value, tuple) else value
        return out

    def changed(self) -> dict[str, Any]:
        """The options that differ from their defaults (what a user set), JSON-able."""
        defaults = type(self)()
        return {k: v for k, v in self.to_dict().items() if v != defaults.to_dict()[k]}

    @classmethod
    def describe(cls) -> list[OptionDoc]:
        """One row per option: name, kind, default, unit, equation, help."""
        rows = []
        for f in dataclasses.fields(cls):
            m = f.metadata
            if "kind" not in m:
                continue
            if f.default is None:
                default = m["auto"] or "chosen by the law"
            elif isinstance(f.default, bool):
                default = "on" if f.default else "off"
            elif isinstance(f.default, tuple):
                default = ",".join(f"{v:g}" for v in f.default)
            elif isinstance(f.default, float):
                default = f"{f.default:g}"
            else:
                default = str(f.default)
            kind = m["kind"]
            if kind == "word" and m["choices"]:
                kind = "|".join(m["choices"])
            elif kind == "joints":
                kind = "per joint"
            elif kind == "integers":
                kind = "whole numbers"
            rows.append(OptionDoc(f.name, kind, default, m["unit"], m["equation"], m["help"]))
        return rows


def _number_text(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def _range_text(m: Mapping[str, Any]) -> str:
    parts = []
    if m["low"] is not None:
        parts.append(f"{'>' if m['low_open'] else '>='} {_number_text(m['low'])}")
    if m["high"] is not None:
        parts.append(f"{'<' if m['high_open'] else '<='} {_number_text(m['high'])}")
    return " and ".join(parts)


def _in_range(x: float, m: Mapping[str, Any]) -> bool:
    lo, hi = m["low"], m["high"]
    if lo is not None and (x <= lo if m["low_open"] else x < lo):
        return False
    return not (hi is not None and (x >= hi if m["high_open"] else x > hi))


def python_value(value: Any) -> Any:
    """NumPy's numbers as Python's (``np.int64(2)`` is 2), in lists, tuples and dicts too.

    A float of fewer than 64 bits is read as its shortest decimal: ``np.float32(0.001)`` is
    0.001, the number that was meant, not 0.0010000000474974513.
    """
    if isinstance(value, np.floating) and value.dtype.itemsize < 8:
        return float(str(value))
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return [python_value(x) for x in value] if value.ndim else python_value(value[()])
    if isinstance(value, list | tuple):
        return type(value)(python_value(x) for x in value)
    if isinstance(value, dict):
        return {k: python_value(v) for k, v in value.items()}
    return value


def _checked(owner: str, f: dataclasses.Field, value: Any) -> Any:
    """The value of field ``f`` normalised (per-joint lists to tuples), or ReplearnError."""
    m = f.metadata
    kind = m["kind"]
    unit = f" {m['unit']}" if m["unit"] else ""
    value = python_value(value)  # np.int64(2) and np.float32(0.001) are numbers too

    def bad(what: str) -> ReplearnError:
        return ReplearnError(f"{owner}: option {f.name} {what}; got {value!r}.")

    if value is None:
        if f.default is None or m["auto"]:
            return None  # chosen by the law (``auto``)
        raise bad("cannot be None")
    if isinstance(value, str) and kind != "word":
        return _checked(owner, f, _from_text(owner, f, value))
    if kind == "switch":
        if isinstance(value, bool):
            return value
        if isinstance(value, int | float) and value in (0, 1):
            return bool(value)
        raise bad("is on or off (true/false, yes/no, 1/0)")
    if kind == "word":
        if not isinstance(value, str):
            raise bad("is a word")
        if m["choices"] and value not in m["choices"]:
            raise bad(f"is one of {_words(m['choices'])}")
        return value
    if kind in ("number", "integer"):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad(f"is one number{unit}" + (f", {_range_text(m)}" if _range_text(m) else ""))
        if not math.isfinite(value):
            raise bad("must be finite")
        if kind == "integer":
            if float(value) != int(value):
                raise bad("is a whole number")
            value = int(value)
        else:
            value = float(value)
        if not _in_range(value, m):
            raise bad(f"must be {_range_text(m)}{unit}")
        return value
    if kind == "integers":
        items = [value] if isinstance(value, int | float) and not isinstance(value, bool) else value
        try:
            numbers = [float(x) for x in items]
        except (TypeError, ValueError):
            raise bad("is one or more whole numbers (e.g. 25,35)") from None
        if not numbers or isinstance(value, bool):
            raise bad("is one or more whole numbers (e.g. 25,35)")
        for x in numbers:
            if not math.isfinite(x) or x != int(x):
                raise bad("is one or more whole numbers (e.g. 25,35)")
            if not _in_range(x, m):
                raise bad(f"must be {_range_text(m)}{unit} for every entry")
        return tuple(int(x) for x in numbers)
    # joints: a number, or a sequence of numbers
    if isinstance(value, bool):
        raise bad("is a number per joint")
    items = [value] if isinstance(value, int | float) else value
    try:
        numbers = [float(x) for x in items]
    except (TypeError, ValueError):
        raise bad("is one number for all joints or one per joint (e.g. 100,50)") from None
    if not numbers:
        raise bad("needs at least one number")
    for x in numbers:
        if not math.isfinite(x):
            raise bad("must be finite on every joint")
        if not _in_range(x, m):
            raise bad(f"must be {_range_text(m)}{unit} on every joint")
    return numbers[0] if isinstance(value, int | float) else tuple(numbers)


def _from_text(owner: str, f: dataclasses.Field, text: str) -> Any:
    """Command-line text to a value of field ``f``'s kind (checked afterwards)."""
    m = f.metadata
    kind = m["kind"]
    raw = text.strip()

    def bad(what: str) -> ReplearnError:
        return ReplearnError(f"{owner}: option {f.name} {what}; got '{text}'.")

    if kind == "word":
        return raw
    if not raw:
        raise bad("needs a value (NAME=VALUE)")
    if kind == "switch":
        low = raw.lower()
        if low in _TRUE or low in _FALSE:
            return low in _TRUE
        raise bad("is on or off (true/false, yes/no, 1/0)")
    if raw.lower() in ("auto", "none", "default") and f.default is None:
        return None
    if raw.lower() == "auto" and m["auto"]:
        return None  # a default that is a number, and "auto" the law's own choice
    parts = [p.strip() for p in raw.split(",")]
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        what = {"joints": "numbers (e.g. 100,50)", "integers": "whole numbers (e.g. 25,35)",
                "integer": "a whole number (e.g. 10)"}.get(kind, "a number (e.g. 0.5)")  # fmt: skip
        raise bad(f"takes {what}") from None
    if kind == "joints":
        return numbers[0] if len(numbers) == 1 else tuple(numbers)
    if kind == "integers":
        return tuple(numbers)
    if len(numbers) != 1:
        raise bad("takes one number, not a list")
    return numbers[0]


_ONE = re.compile(r"\((\d+)\.(\d+)\)")
_RANGE = re.compile(r"\((\d+)\.(\d+)\)\s*-\s*\((\d+)\.(\d+)\)")


def expand(*specs: str) -> tuple[str, ...]:
    """Equation labels with ranges expanded.

    ``expand("(2.16)-(2.18)", "(2.24)")`` is ``("(2.16)", "(2.17)", "(2.18)", "(2.24)")``.

    Raises:
        ReplearnError: a label that is not ``(C.N)`` or a range across chapters or backwards.
    """
    out: list[str] = []
    for spec in specs:
        for part in (p.strip() for p in spec.split(",")):
            found = _RANGE.fullmatch(part)
            if found:
                c1, n1, c2, n2 = (int(g) for g in found.groups())
                if c1 != c2 or n2 < n1:
                    raise ReplearnError(f"bad equation range '{part}': (C.N)-(C.M) with M >= N.")
                out.extend(f"({c1}.{n})" for n in range(n1, n2 + 1))
            elif _ONE.fullmatch(part):
                out.append(part)
            else:
                raise ReplearnError(f"bad equation label '{part}': write (C.N) or (C.N)-(C.M).")
    return tuple(dict.fromkeys(out))
