"""Every law over every plant: adapters that carry a rigid law to another plant.

:func:`adapt` gives the law itself where it drives the plant natively (``Controller.plants``),
else the law inside the adapter for that plant type (:data:`ADAPTERS`), else a ReplearnError
with the reason (:func:`refusal`). The registry's :func:`~replearn.controllers.make_controller`
and :func:`~replearn.runs.loop.learn` use it.
"""

from __future__ import annotations

from typing import Any

from replearn.controllers.adapters.base import OverPlant
from replearn.controllers.adapters.flexible import MotorLoopOptions, OverFlexible
from replearn.controllers.adapters.force import ForceLoopOptions, OverConstraint, OverWall
from replearn.controllers.base import Controller
from replearn.errors import ReplearnError
from replearn.options import Options
from replearn.plants.base import Plant
from replearn.plants.constrained import ConstrainedPlant
from replearn.plants.contact import ContactPlant
from replearn.plants.flexible import FlexiblePlant
from replearn.plants.rigid import RigidPlant

__all__ = [
    "ADAPTERS",
    "ForceLoopOptions",
    "MotorLoopOptions",
    "OverConstraint",
    "OverFlexible",
    "OverPlant",
    "OverWall",
    "adapt",
    "adapter_for",
    "refusal",
    "split_options",
]

#: plant type -> the adapter that carries a rigid law to it.
ADAPTERS: dict[type[Plant], type[OverPlant]] = {
    FlexiblePlant: OverFlexible,
    ConstrainedPlant: OverConstraint,
    ContactPlant: OverWall,
}


def _kind(plant: Plant | type[Plant]) -> type[Plant]:
    return plant if isinstance(plant, type) else type(plant)


def adapter_for(law: type[Controller], plant: Plant | type[Plant]) -> type[OverPlant] | None:
    """The adapter that carries ``law`` to ``plant``, or None (native, or not possible)."""
    kind = _kind(plant)
    if issubclass(kind, law.plants) or not issubclass(RigidPlant, law.plants):
        return None
    if any(issubclass(kind, refused) for refused in law.refuses):
        return None
    for plant_type, adapter in ADAPTERS.items():
        if issubclass(kind, plant_type):
            return adapter
    return None


def refusal(law: type[Controller], plant: Plant | type[Plant]) -> str | None:
    """Why ``law`` cannot run on ``plant`` (one line, a property of the law), or None."""
    kind = _kind(plant)
    if issubclass(kind, law.plants) or adapter_for(law, kind) is not None:
        return None
    kinds = ", ".join(p.kind for p in law.plants)
    refused = [why for t, why in law.refuses.items() if issubclass(kind, t)]
    why = (refused[0] if refused else "") or getattr(law, "plant_reason", "")
    why = why or f"it is written for {kinds} plants only"
    return (
        f"controller '{law.name}' does not run on a {kind.kind} plant: {why}. Pick another "
        "controller (`replearn controllers --plants`)."
    )


def split_options(
    law: type[Controller], plant: Plant | type[Plant] | None, values: dict[str, Any]
) -> tuple[dict[str, Any], dict[str, Any]]:
    """(the law's options, the adapter's options) out of one mapping of options by name."""
    adapter = None if plant is None else adapter_for(law, plant)
    if adapter is None:
        return dict(values), {}
    own = set(adapter.Options.names()) - set(law.Options.names())
    outer = {k: v for k, v in values.items() if str(k).strip().replace("-", "_") in own}
    inner = {k: v for k, v in values.items() if k not in outer}
    return inner, outer


def adapter_options(
    law: type[Controller], plant: Plant | type[Plant] | None, values: dict[str, Any]
) -> tuple[Options, ...]:
    """The law's Options and (when adapted) the adapter's, from one mapping of options."""
    inner, outer = split_options(law, plant, values)
    adapter = None if plant is None else adapter_for(law, plant)
    checked = (law.Options.from_mapping(inner),)
    return checked if adapter is None else (*checked, adapter.Options.from_mapping(outer))


def adapt(controller: Controller, plant: Plant | type[Plant], **options: Any) -> Controller:
    """``controller`` itself on a plant it drives natively, else inside its adapter.

    Raises:
        ReplearnError: no adapter carries this law to this plant (the reason, one line).
    """
    if issubclass(_kind(plant), controller.plants):
        return controller
    adapter = None if isinstance(controller, OverPlant) else adapter_for(type(controller), plant)
    if adapter is None:
        raise ReplearnError(refusal(type(controller), plant) or "no adapter")
    return adapter(controller, adapter.Options.from_mapping(options))
