"""Every controller by its name, found by scanning this package (one law per module)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from typing import Any

from replearn.controllers.base import Controller
from replearn.errors import ReplearnError
from replearn.options import Options
from replearn.plants.base import Plant

_SKIP = {"base", "registry"}


def controller_classes() -> dict[str, type[Controller]]:
    """Name -> class for every concrete controller in replearn.controllers."""
    import replearn.controllers as package

    found: dict[str, type[Controller]] = {}
    for info in pkgutil.iter_modules(package.__path__):
        if info.name in _SKIP or info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{package.__name__}.{info.name}")
        for obj in vars(module).values():
            if (
                inspect.isclass(obj)
                and issubclass(obj, Controller)
                and not inspect.isabstract(obj)
                and obj.__module__ == module.__name__
                and getattr(obj, "name", None)
            ):
                found[obj.name] = obj
    return dict(sorted(found.items()))


def controller_class(name: str, plant: Plant | type[Plant] | None = None) -> type[Controller]:
    """The class of ``--controller NAME`` (for a ``plant`` it does not drive, its variant).

    For a ``plant`` (or its type) that the law does not drive itself, the variant that does
    its job there (:attr:`Controller.variants`).

    Raises:
        ReplearnError: unknown name, with the close ones and every known one.
    """
    classes = controller_classes()
    if name not in classes:
        import difflib

        close = difflib.get_close_matches(name, list(classes), n=3)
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
    (:attr:`Controller.variants`) gives the variant.

    Raises:
        ReplearnError: unknown name (with the known ones), or an option it does not take.
    """
    cls = controller_class(name, plant)
    if cls.Options is not Options:
        return cls(cls.Options.from_mapping(options))
    # TRANSITIONAL: laws not yet converted to an Options dataclass.
    params = inspect.signature(cls.__init__).parameters
    unknown = [k for k in options if k not in params]
    if unknown:
        takes = [p for p in params if p != "self"]
        raise ReplearnError(
            f"controller '{name}' has no option {', '.join(unknown)}; it takes: "
            f"{', '.join(takes) or 'nothing'}."
        )
    return cls(**options)
