"""Every controller by its name, found by scanning this package (one law per module)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from typing import Any

from replearn.controllers.base import Controller
from replearn.errors import ReplearnError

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


def make_controller(name: str, plant: str | None = None, **options: Any) -> Controller:
    """A controller by its ``--controller`` name, with gains and options by keyword.

    Given the ``plant`` kind, a law that has a variant for that kind of plant
    (:attr:`Controller.variants`) gives the variant.

    Raises:
        ReplearnError: unknown name (with the known ones), or an option it does not take.
    """
    classes = controller_classes()
    if name not in classes:
        import difflib

        close = difflib.get_close_matches(name, list(classes), n=3)
        hint = f" Did you mean {', '.join(close)}?" if close else ""
        raise ReplearnError(f"unknown controller '{name}'.{hint} Known: {', '.join(classes)}.")
    cls = classes[name]
    if plant is not None and plant not in cls.plants and plant in cls.variants:
        cls = classes[cls.variants[plant]]
    return cls(cls.Options.from_mapping(options))
