"""A sweep's spec: a base RunConfig and the axes to vary, expanded into checked RunConfigs.

The TOML form::

    [base]                      # a RunConfig (the fields of RunConfig.to_dict)
    controller = "pd-feedforward"
    trials = 5
    [base.gains]
    beta = 0.5

    [grid]                      # field -> values: the cartesian product
    robot = ["two_link_ch4", "two_link_ch8"]
    "gains.beta" = [0.2, 0.5, 1.0]

    [random]                    # draws: N, seeded; field -> [low, high], uniform
    draws = 4
    seed = 1
    model_error = [0.0, 0.3]

    [sweep]                     # how the runs are made (not what they are): optional
    batch = 64                  # most runs per lockstep task (1: no batching)
    fast_dynamics = false       # abaInParallel in a batch: equal to rounding (~1e-12)
    max_runs = 100000           # the cap on grid points x draws (the default)

An axis is a field of :class:`~replearn.runs.config.RunConfig` (``robot``, ``trials``,
``model_error``, ...), a gain as ``gains.NAME``, or the plant as ``flexible``,
``constraint``, ``wall`` (``false`` in a list: the rigid robot) and ``force``. Grid and
random axes may be combined: every grid point runs with every draw (the same draws).
Every run is made and checked before any runs, so a bad spec is one error. The ``[sweep]``
table says how the runs are made, not which: it is not part of the spec's fingerprint, so a
sweep's folder can be finished with other settings (``--batch``, ``--fast-dynamics`` on the
command line win over it).

A spec is refused before any run is built when it makes more than :data:`MAX_RUNS` runs
(the grid's product times the draws); ``max_runs`` in ``[sweep]`` or ``--max-runs`` raises
the cap. The file is read within the config cap of :mod:`replearn.fileio` (64 MB).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from replearn.errors import ReplearnError
from replearn.fileio import as_path, did_you_mean, parse_toml, read_text
from replearn.runs.config import NOT_RESULT_FIELDS, RunConfig
from replearn.scenarios import PLANT_KEYS

#: the plant as axes (``RunConfig.with_changes`` keys): one wrapper's spec (``false``: the
#: rigid robot) and the force.
PLANT_AXES = PLANT_KEYS
#: RunConfig fields that cannot be an axis (``keep`` changes no figure of a row).
_NOT_AXES = {"gains", "plant", *NOT_RESULT_FIELDS}
#: the version of the spec's layout, kept in a sweep's manifest.
SPEC_VERSION = 1
#: the settings of the ``[sweep]`` table (how the runs are made).
SWEEP_SETTINGS = ("batch", "fast_dynamics", "max_runs")
#: most runs a spec may make (grid points x draws) unless ``max_runs`` raises it.
MAX_RUNS = 100_000


def canonical_json(data: Any) -> str:
    """One text per value: sorted keys, no spaces (what keys and fingerprints hash)."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def run_key(config: RunConfig) -> str:
    """The stable key of a run: the hash of its config's canonical JSON (16 hex digits)."""
    return hashlib.sha256(canonical_json(config.result_dict()).encode()).hexdigest()[:16]


def _field_kinds() -> dict[str, str]:
    return {
        f.name: f.metadata.get("kind", "other")
        for f in dataclasses.fields(RunConfig)
        if f.name not in _NOT_AXES
    }


def axis_names() -> list[str]:
    """Every name an axis may have (``gains.NAME`` for any NAME)."""
    return [*_field_kinds(), *PLANT_AXES, "gains.NAME"]


def _check_axis(name: str, where: str) -> None:
    if name.startswith("gains."):
        if not name[len("gains.") :].strip():
            raise ReplearnError(f"sweep [{where}]: '{name}' names no gain; write gains.NAME.")
        return
    if name in _field_kinds() or name in PLANT_AXES:
        return
    raise ReplearnError(
        f"sweep [{where}]: '{name}' is not a field to vary; use one of {', '.join(axis_names())}."
    )


def _flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"gains": {"beta": [...]}}`` (TOML's ``gains.beta = [...]``) -> ``{"gains.beta": ...}``."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, f"{name}."))
        else:
            out[name] = v
    return out


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its number in the spec's order, its key, its axis values, config."""

    index: int
    key: str
    values: dict[str, Any]
    config: RunConfig


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep: the base config, the grid and random axes, and every run.

    Attributes:
        base: the RunConfig every run starts from.
        grid: axis -> values (the cartesian product, in the order given).
        random: axis -> (low, high); ``draws`` runs per grid point, seeded by ``seed``.
        draws: number of random draws (0 without a ``[random]`` table).
        seed: the random draws' seed.
        source: where the spec was read from (for messages), or ''.
        batch: the ``[sweep]`` table's most runs per lockstep task, or None (the default).
        fast_dynamics: the ``[sweep]`` table's choice of abaInParallel in a batch, or None.
        max_runs: the cap on the number of runs this spec was checked against.
            None of the last three is part of :meth:`to_dict` (nor the fingerprint): they do
            not change which runs a sweep holds.
    """

    base: RunConfig
    grid: dict[str, list[Any]]
    random: dict[str, tuple[float, float]]
    draws: int = 0
    seed: int = 0
    source: str = ""
    batch: int | None = None
    fast_dynamics: bool | None = None
    max_runs: int = MAX_RUNS

    @property
    def axes(self) -> list[str]:
        """The swept axes: grid ones, then random ones."""
        return [*self.grid, *self.random]

    def to_dict(self) -> dict[str, Any]:
        """The spec as JSON-able data (what a sweep's folder keeps to refuse another spec)."""
        return {
            "version": SPEC_VERSION,
            "base": self.base.result_dict(),
            "grid": {k: list(v) for k, v in self.grid.items()},
            "random": (
                {"draws": self.draws, "seed": self.seed}
                | {k: list(v) for k, v in self.random.items()}
                if self.draws
                else {}
            ),
        }

    def fingerprint(self) -> str:
        """A hash of :meth:`to_dict` (the same spec, however written, gives the same one)."""
        return hashlib.sha256(canonical_json(self.to_dict()).encode()).hexdigest()[:16]

    def points(self) -> list[dict[str, Any]]:
        """The axis values of every run, in order: grid points times random draws."""
        names = list(self.grid)
        grid_points = [
            dict(zip(names, combo, strict=True)) for combo in itertools.product(*self.grid.values())
        ]
        if not self.draws:
            return grid_points
        rng = np.random.default_rng(self.seed)
        kinds = _field_kinds()
        draws = []
        for _ in range(self.draws):
            draw: dict[str, float | int] = {}
            for name, (low, high) in self.random.items():
                if kinds.get(name) == "integer":
                    draw[name] = int(rng.integers(int(low), int(high), endpoint=True))
                else:
                    draw[name] = float(rng.uniform(low, high))
            draws.append(draw)
        return [g | d for g in grid_points for d in draws]

    def runs(self) -> list[Run]:
        """Every run as a checked RunConfig with its key (duplicates kept once, first wins).

        Raises:
            ReplearnError: a run whose config is refused (which run, and why).
        """
        out: list[Run] = []
        seen: set[str] = set()
        for values in self.points():
            try:
                config = apply(self.base, values)
            except ReplearnError as exc:
                at = ", ".join(f"{k}={v!r}" for k, v in values.items())
                raise ReplearnError(
                    f"sweep{' ' + self.source if self.source else ''}: the run with {at} is "
                    f"refused: {' '.join(str(exc).split())}"
                ) from None
            key = run_key(config)
            if key in seen:
                continue
            seen.add(key)
            out.append(Run(len(out), key, values, config))
        return out


def apply(base: RunConfig, values: Mapping[str, Any]) -> RunConfig:
    """The base config with one run's axis values (gains merged, plant axes as flags)."""
    changes: dict[str, Any] = {}
    gains = dict(base.gains)
    plant = base.plant.flags()
    for name, value in values.items():
        if name.startswith("gains."):
            gains[name[len("gains.") :]] = value
        elif name in PLANT_AXES:
            if value is False:  # `flexible = [false, "1e4,0.1"]`: the rigid robot
                plant = {k: v for k, v in plant.items() if k != name}
            else:
                if name != "force":
                    plant = {k: v for k, v in plant.items() if k == "force"}
                plant[name] = value
        elif name == "lock":
            changes[name] = (value,) if isinstance(value, str) else tuple(value)
        else:
            changes[name] = value
    if gains != dict(base.gains):
        changes["gains"] = gains
    if plant != base.plant.flags():
        from replearn.runs.config import PlantConfig

        changes["plant"] = PlantConfig.from_flags(**plant)
    return base.with_changes(**changes)


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def spec_from_dict(
    data: Mapping[str, Any], source: str = "", *, max_runs: int | None = None
) -> SweepSpec:
    """A SweepSpec from the TOML's tables (``base``, ``grid``, ``random``, ``sweep``).

    ``max_runs``: the cap on grid points x draws (None: the ``[sweep]`` table's
    ``max_runs``, else :data:`MAX_RUNS`), checked before any run is built.

    Raises:
        ReplearnError: an unknown table or axis, an empty list, a bad range, a bad run, a
            bad ``[sweep]`` setting, more runs than the cap.
    """
    where = f"sweep{' ' + source if source else ''}"
    if not isinstance(data, Mapping):
        raise ReplearnError(
            f"{where}: a spec is a table of tables ([base], [grid], ...); got "
            f"{type(data).__name__}."
        )
    tables = ("base", "grid", "random", "sweep")
    for name in data:
        if name not in tables:
            raise ReplearnError(
                f"{where}: unknown table {str(name)!r:.60}.{did_you_mean(name, tables)} A spec "
                "has [base], [grid], [random] and [sweep]."
            )
    batch, fast_dynamics, table_cap = _settings(data.get("sweep", {}), where)
    cap = _cap(max_runs, where) if max_runs is not None else table_cap or MAX_RUNS
    base_data = data.get("base", {})
    if not isinstance(base_data, Mapping):
        raise ReplearnError(f"{where}: [base] must be a table of RunConfig fields.")
    try:
        base = RunConfig.from_dict(base_data)
    except ReplearnError as exc:
        raise ReplearnError(f"{where}: [base]: {' '.join(str(exc).split())}") from None

    grid_data = data.get("grid", {})
    if not isinstance(grid_data, Mapping):
        raise ReplearnError(f"{where}: [grid] must be a table of field = [values].")
    grid: dict[str, list[Any]] = {}
    for name, values in _flatten(grid_data).items():
        _check_axis(name, "grid")
        if not isinstance(values, list) or not values:
            raise ReplearnError(
                f"{where}: [grid] {name} takes a non-empty list of values; got {values!r}."
            )
        grid[name] = list(values)

    random: dict[str, tuple[float, float]] = {}
    draws = seed = 0
    random_data = data.get("random")
    if random_data is not None:
        if not isinstance(random_data, Mapping):
            raise ReplearnError(f"{where}: [random] must be a table (draws, seed, ranges).")
        random_data = _flatten(random_data)
        draws = random_data.pop("draws", None)
        seed = random_data.pop("seed", 0)
        if isinstance(draws, bool) or not isinstance(draws, int) or draws < 1:
            raise ReplearnError(f"{where}: [random] needs draws = N (N >= 1); got {draws!r:.40}.")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ReplearnError(f"{where}: [random] seed is a whole number >= 0; got {seed!r}.")
        if not random_data:
            raise ReplearnError(f"{where}: [random] has draws but no field = [low, high].")
        kinds = _field_kinds()
        for name, bounds in random_data.items():
            _check_axis(name, "random")
            if name in grid:
                raise ReplearnError(f"{where}: {name} is in both [grid] and [random].")
            numeric = name.startswith("gains.") or name == "force"
            kind = kinds.get(name, "number" if numeric else "other")
            if kind not in ("number", "integer"):
                raise ReplearnError(
                    f"{where}: [random] {name} is not a number to draw; list its values in "
                    "[grid] instead."
                )
            if (
                not isinstance(bounds, list)
                or len(bounds) != 2
                or not all(_number(b) for b in bounds)
                or bounds[0] > bounds[1]
            ):
                raise ReplearnError(
                    f"{where}: [random] {name} takes [low, high] with low <= high; got {bounds!r}."
                )
            random[name] = (bounds[0], bounds[1])
    if not grid and not random:
        raise ReplearnError(
            f"{where}: nothing to vary; add a [grid] (field = [values]) or a [random] table."
        )
    total = math.prod(len(v) for v in grid.values()) * max(draws, 1)
    if total > cap:
        sizes = [*(str(len(v)) for v in grid.values()), *([f"{draws} draws"] if draws else [])]
        raise ReplearnError(
            f"{where}: {' x '.join(sizes)} make {total} runs, above the cap of {cap}; vary "
            "fewer values, or raise the cap (max_runs in [sweep], or --max-runs)."
        )
    return SweepSpec(base, grid, random, draws, seed, source, batch, fast_dynamics, cap)


def _cap(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ReplearnError(
            f"{where}: max_runs is a whole number >= 1 (default {MAX_RUNS}); got {value!r:.40}."
        )
    return value


def _settings(table: Any, where: str) -> tuple[int | None, bool | None, int | None]:
    """The ``[sweep]`` table's ``batch``, ``fast_dynamics``, ``max_runs`` (None: not given)."""
    if not isinstance(table, Mapping):
        raise ReplearnError(f"{where}: [sweep] must be a table ({', '.join(SWEEP_SETTINGS)}).")
    for name in table:
        if name not in SWEEP_SETTINGS:
            raise ReplearnError(
                f"{where}: [sweep] has no setting {str(name)!r:.60}."
                f"{did_you_mean(name, SWEEP_SETTINGS)} It takes {', '.join(SWEEP_SETTINGS)}."
            )
    batch = table.get("batch")
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int) or batch < 1):
        raise ReplearnError(
            f"{where}: [sweep] batch is a whole number >= 1 (1: no batching); got {batch!r}."
        )
    fast = table.get("fast_dynamics")
    if fast is not None and not isinstance(fast, bool):
        raise ReplearnError(f"{where}: [sweep] fast_dynamics is true or false; got {fast!r}.")
    cap = table.get("max_runs")
    return batch, fast, None if cap is None else _cap(cap, f"{where}: [sweep]")


def load_spec(
    spec: str | Path | Mapping[str, Any] | SweepSpec, *, max_runs: int | None = None
) -> SweepSpec:
    """A SweepSpec from a TOML file, a mapping of its tables, or a SweepSpec.

    ``max_runs`` raises (or lowers) the cap on the number of runs (:func:`spec_from_dict`).

    Raises:
        ReplearnError: a missing, too large, non-UTF-8 or invalid file, or a bad spec.
    """
    if isinstance(spec, SweepSpec):
        return spec
    if isinstance(spec, Mapping):
        return spec_from_dict(spec, max_runs=max_runs)
    path = as_path(spec, "sweep")
    text = read_text(path, "sweep", "config", "give a .toml file")
    data = parse_toml(text, f"sweep: '{path}'")
    return spec_from_dict(data, str(path), max_runs=max_runs)
