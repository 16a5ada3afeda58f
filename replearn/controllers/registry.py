"""Every controller by its name: the laws of this package (one per module) and registered ones."""

from __future__ import annotations

import difflib
import functools
import importlib
import inspect
import pkgutil
from pathlib import Path
from typing import Any, TypeVar

from replearn.controllers.base import Controller
from replearn.errors import ReplearnError
from replearn.plants.base import Plant

_SKIP = {"base", "registry", "matrix"}
#: laws registered from outside the package (:func:`register`), by name.
_REGISTERED: dict[str, type[Controller]] = {}

C = TypeVar("C", bound=type[Controller])


def register(cls: C) -> C:
    """Make a law of your own known by its ``name`` (``--controller``, ``replearn.run``).

    Use it as a class decorator. A law in a module of ``replearn/controllers/`` is found
    without it.

    Raises:
        ReplearnError: the class is no concrete Controller, has no name, or its name is
            taken by another law.
    """
    if not (inspect.isclass(cls) and issubclass(cls, Controller)) or inspect.isabstract(cls):
        raise ReplearnError(f"register takes a concrete Controller class; got {cls!r}.")
    name = getattr(cls, "name", None)
    if not name:
        raise ReplearnError(f"{cls.__name__} needs a class attribute name (its --controller).")
    taken = controller_classes().get(name)
    if taken is not None and taken is not cls and taken.__qualname__ != cls.__qualname__:
        raise ReplearnError(f"a controller named '{name}' exists already ({taken.__name__}).")
    _REGISTERED[name] = cls
    return cls


def controller_classes() -> dict[str, type[Controller]]:
    """Name -> class for every concrete controller: this package's and registered ones."""
    return dict(sorted({**_package_classes(), **_REGISTERED}.items()))


@functools.cache
def _package_classes() -> dict[str, type[Controller]]:
    """The laws of replearn/controllers/, found by importing its modules (once a process)."""
    found: dict[str, type[Controller]] = {}
    for info in pkgutil.iter_modules([str(Path(__file__).parent)]):
        if info.name in _SKIP or info.name.startswith("_"):
            continue
        module = importlib.import_module(f"replearn.controllers.{info.name}")
        for obj in vars(module).values():
            if (
                inspect.isclass(obj)
                and issubclass(obj, Controller)
                and not inspect.isabstract(obj)
                and obj.__module__ == module.__name__
                and getattr(obj, "name", None)
            ):
                found[obj.name] = obj
    return found


def controller_class(name: str, plant: Plant | type[Plant] | None = None) -> type[Controller]:
    """The class of ``--controller NAME`` (for a ``plant`` it does not drive, its variant).

    For a ``plant`` (or its type) that the law does not drive itself, the variant that does
    its job there (:attr:`Controller.variants`).

    Raises:
        ReplearnError: unknown name, with the close ones and every known one.
    """
    classes = controller_classes()
    if name not in classes:
        close = difflib.get_close_matches(str(name), list(classes), n=3)
        hint = f" Did you mean {', '.join(close)}?" if close else ""
        raise ReplearnError(f"unknown controller '{name}'.{hint} Known: {', '.join(classes)}.")
    cls = classes[name]
    kind = plant if plant is None or isinstance(plant, type) else type(plant)
    if kind is not None and not issubclass(kind, cls.plants):
        for plant_type, variant in cls.variants.items():
            if issubclass(kind, plant_type):
                return classes[variant]
    return cls


def make_controller(
    name: str, plant: Plant | type[Plant] | None = None, **options: Any
) -> Controller:
    """A controller by its ``--controller`` name, with gains and options by keyword.

    Given the ``plant`` (or its type), a law that has a variant for that type of plant
    (:attr:`Controller.variants`) gives the variant; a rigid law on a plant it does not drive
    natively comes inside the adapter for that plant
    (:func:`replearn.controllers.adapters.adapt`), and
    the options the adapter takes (``torque_gain``, ``force_ki``, ...) go to the adapter.

    Raises:
        ReplearnError: unknown name (with the known ones), an option it does not take, or a
            law that cannot run on that plant (the reason).
    """
    cls = controller_class(name, plant)
    if plant is None:
        return cls(cls.Options.from_mapping(options))
    from replearn.controllers.adapters import adapt, refusal, split_options

    reason = refusal(cls, plant)
    if reason is not None:
        raise ReplearnError(reason)
    inner, outer = split_options(cls, plant, options)
    return adapt(cls(cls.Options.from_mapping(inner)), plant, **outer)
