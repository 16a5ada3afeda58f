"""The thesis equations a law or a plant implements, as one machine-readable index."""

from __future__ import annotations

import re

from replearn.errors import ReplearnError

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
