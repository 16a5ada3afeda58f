"""Which law runs on which kind of plant: ``replearn controllers --plants``.

A cell is 'runs' (the law drives that plant natively), 'runs over ADAPTER' (a law for rigid
arms carried there by :mod:`replearn.controllers.adapters`), 'as VARIANT' (another law does its job
there, :attr:`~replearn.controllers.base.Controller.variants`), or the one-line reason it
cannot (:func:`replearn.controllers.adapters.refusal`, the error the run gives).
"""

from __future__ import annotations

from replearn.controllers.registry import controller_class, controller_classes
from replearn.plants.base import Plant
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

#: the adapter's short name in a cell.
_SHORT = {"OverFlexible": "motor loop", "OverConstraint": "projection", "OverWall": "projection"}


def cell(name: str, plant: type[Plant]) -> str:
    """'runs', 'runs over ...', 'as VARIANT', or 'no: REASON'."""
    from replearn.controllers.adapters import adapter_for, refusal

    cls = controller_class(name, plant)
    if cls.name != name:
        inner = cell(cls.name, plant)
        return f"as {cls.name}" if inner == "runs" else f"as {cls.name} ({inner})"
    if issubclass(plant, cls.plants):
        return "runs"
    adapter = adapter_for(cls, plant)
    if adapter is not None:
        return f"runs ({_SHORT.get(adapter.__name__, adapter.__name__)})"
    reason = refusal(cls, plant) or ""
    return "no: " + reason.split(": ", 1)[-1].split(". Pick")[0]


def plant_matrix(reasons: bool = True) -> str:
    """The law x plant table, one row per law; the reasons of the refused cells below it."""
    names = list(controller_classes())
    width = max(len(n) for n in names) + 2
    cols = [c for c, _ in PLANT_COLUMNS]
    rows = [f"{'law':<{width}}" + "".join(f"{c:<24}" for c in cols)]
    notes: dict[str, str] = {}
    for name in names:
        cells = []
        for _, plant in PLANT_COLUMNS:
            text = cell(name, plant)
            if text.startswith("no: "):
                notes[name] = text[4:]
                text = "no (see below)"
            cells.append(f"{text:<24}")
        rows.append(f"{name:<{width}}" + "".join(cells))
    if reasons and notes:
        rows.append("")
        rows.extend(f"{name}: {why}." for name, why in notes.items())
    return "\n".join(rows)
