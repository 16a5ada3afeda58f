"""The thesis case studies, one module each, found by name (``replearn reproduce chN``)."""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable

from replearn.cases.base import CaseResult, Claim
from replearn.errors import ReplearnError


def case_names() -> list[str]:
    """Names of the case modules (ch4, ch5, ...)."""
    import replearn.cases as package

    return sorted(
        (m.name for m in pkgutil.iter_modules(package.__path__) if m.name.startswith("ch")),
        key=lambda s: int(s[2:]) if s[2:].isdigit() else 99,
    )


def case(name: str) -> Callable[..., CaseResult]:
    """The ``reproduce`` function of case ``name``."""
    if name not in case_names():
        raise ReplearnError(f"unknown case '{name}'; known: {', '.join(case_names()) or 'none'}.")
    return importlib.import_module(f"replearn.cases.{name}").reproduce


__all__ = ["CaseResult", "Claim", "case", "case_names"]
