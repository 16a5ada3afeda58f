"""Which law runs on which kind of plant: ``replearn controllers --plants``."""

from __future__ import annotations

from replearn.controllers.registry import controller_class, controller_classes
from replearn.plants.constrained import ConstrainedPlant
from replearn.plants.contact import ContactPlant
from replearn.plants.flexible import FlexiblePlant
from replearn.plants.rigid import RigidPlant

#: the columns: a plant type and the flag that makes it.
PLANT_COLUMNS = (
    ("rigid", RigidPlant),
    ("flexible", FlexiblePlant),
    ("constraint", ConstrainedPlant),
    ("wall", ContactPlant),
)


def cell(name: str, plant: type) -> str:
    """'runs', 'runs as VARIANT', or 'no'."""
    cls = controller_class(name, plant)
    if not issubclass(plant, cls.plants):
        return "no"
    return "runs" if cls.name == name else f"as {cls.name}"


def plant_matrix() -> str:
    """The law x plant table, one row per law."""
    names = list(controller_classes())
    width = max(len(n) for n in names) + 2
    cols = [c for c, _ in PLANT_COLUMNS]
    rows = [f"{'law':<{width}}" + "".join(f"{c:<18}" for c in cols)]
    for name in names:
        rows.append(f"{name:<{width}}" + "".join(f"{cell(name, p):<18}" for _, p in PLANT_COLUMNS))
    return "\n".join(rows)
