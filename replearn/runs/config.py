"""One description of a run: what ``replearn run`` does, a result embeds, and a sweep stores.

A :class:`RunConfig` is frozen and checked when it is made; it round-trips through JSON
(:meth:`RunConfig.to_dict` / :meth:`RunConfig.from_dict`) and TOML
(:meth:`RunConfig.to_toml` / :func:`load_config`). The command line's flags of
``replearn run`` are read from its fields (their help, units and defaults).
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from replearn.errors import ReplearnError
from replearn.options import Options, integer, number, switch, word

#: the version of the config's layout, written into every config.
CONFIG_VERSION = 1

#: the plant wrappers and the flag that gives each one's spec.
PLANT_KINDS = {
    "rigid": None,
    "flexible": "--flexible",
    "constraint": "--constraint",
    "wall": "--wall",
}

#: most samples one trial may have (duration / dt); ``max_samples`` lifts it.
MAX_SAMPLES = 200_000

#: what ``keep`` takes (:class:`replearn.runs.history.Keep`).
KEEP_CHOICES = ("first-best-last", "all")
#: fields that say what a History keeps, not what its trials are: left out of
#: :meth:`RunConfig.result_dict` (a sweep's run keys and columns).
NOT_RESULT_FIELDS = ("keep",)

DEFAULT_ROBOT = "two_link_ch4"
DEFAULT_CONTROLLER = "two-mode"


@dataclass(frozen=True)
class PlantConfig:
    """The plant around the robot: rigid, or a wrapper with its spec in the option grammar.

    Attributes:
        kind: 'rigid', 'flexible', 'constraint' or 'wall'.
        spec: the wrapper's text (:data:`replearn.scenarios.grammar.GRAMMAR`):
            ``1e4,0.1`` for flexible joints, ``plane:z=0.30`` for a constraint, ``x>0.7``
            for a wall; empty for a rigid robot.
        force: the desired contact force on a constraint or a wall, N (None: the
            scenario's default, 0 N on a constraint and 10 N on a wall).
    """

    kind: str = "rigid"
    spec: str = ""
    force: float | None = None

    def __post_init__(self) -> None:
        from replearn.scenarios.grammar import parse_flexible, parse_surface, parse_wall

        if self.kind not in PLANT_KINDS:
            raise ReplearnError(
                f"plant kind '{self.kind}' is unknown; choose one of {', '.join(PLANT_KINDS)}."
            )
        if not isinstance(self.spec, str):
            raise ReplearnError(f"a plant's spec is text (e.g. 'plane:z=0.30'); got {self.spec!r}.")
        flag = PLANT_KINDS[self.kind]
        if flag is None:
            if self.spec:
                raise ReplearnError(
                    f"a rigid plant takes no spec; got '{self.spec}' (add --flexible, "
                    "--constraint or --wall)."
                )
        elif not self.spec.strip():
            raise ReplearnError(f"{flag} needs a value (it is empty); e.g. {_EXAMPLES[self.kind]}.")
        elif self.kind == "flexible":
            parse_flexible(self.spec, None)
        elif self.kind == "constraint":
            parse_surface(self.spec)
        else:
            parse_wall(self.spec)
        if self.force is not None:
            if self.kind not in ("constraint", "wall"):
                raise ReplearnError(
                    "--force needs a surface to press on: add --constraint or --wall."
                )
            if isinstance(self.force, bool) or not isinstance(self.force, int | float):
                raise ReplearnError(f"--force is a number of N; got {self.force!r}.")
            if not math.isfinite(self.force) or self.force < 0:
                raise ReplearnError(f"--force must be a finite force >= 0 N; got {self.force}.")
            object.__setattr__(self, "force", float(self.force))

    @classmethod
    def from_flags(
        cls,
        flexible: str | None = None,
        constraint: str | None = None,
        wall: str | None = None,
        force: float | None = None,
    ) -> PlantConfig:
        """The plant of ``--flexible``, ``--constraint``, ``--wall`` and ``--force``."""
        chosen = {
            k: v
            for k, v in (("flexible", flexible), ("constraint", constraint), ("wall", wall))
            if v is not None
        }
        if len(chosen) > 1:
            raise ReplearnError(
                f"choose one of --flexible, --constraint, --wall; got {', '.join(chosen)}."
            )
        if not chosen:
            return cls("rigid", "", force)
        kind, spec = next(iter(chosen.items()))
        return cls(kind, str(spec), force)

    def flags(self) -> dict[str, Any]:
        """The keyword form: ``{"flexible": ...}`` or ``{"constraint": ..., "force": ...}``."""
        out: dict[str, Any] = {}
        if self.kind != "rigid":
            out[self.kind] = self.spec
        if self.force is not None:
            out["force"] = self.force
        return out


_EXAMPLES = {"flexible": "1e4,0.1", "constraint": "plane:z=0.30", "wall": "x>0.7"}


@dataclass(frozen=True)
class RunConfig(Options):
    """A run: the robot and its model, the motion, the plant, the law, how the trials run.

    Every field has a unit and a default; a bad value is refused when the config is made.
    """

    owner = "run"

    robot: str = word(DEFAULT_ROBOT, help="URDF path, robots/ name or example-robot-data name")
    controller: str = word(DEFAULT_CONTROLLER, help="a law of `replearn controllers`")
    trajectory: str = word(
        "auto",
        help="the motion: auto (the thesis motion of a thesis arm), default, ch4, ch6, ch8 or ch10",
    )
    motion: str | None = word(
        None,
        help="a motion file: CSV (t + a column per joint) or NPZ samples, or waypoints (CSV "
        "without t, TOML); replaces trajectory",
        auto="the trajectory",
    )
    trials: int = integer(10, help="number of trials", low=1, high=100_000)
    duration: float | None = number(
        None, unit="s", help="trial length", low=0.0, low_open=True, auto="the motion's own"
    )
    dt: float = number(1e-3, unit="s", help="sample time", low=0.0, low_open=True, high=1.0)
    model_error: float = number(
        0.2,
        help="relative error of the controller's model (masses and inertias)",
        low=0.0,
        high=0.9,
    )
    model: str | None = word(
        None,
        help="the controller's model as a robot of its own (replaces model_error)",
        auto="the robot with model_error",
    )
    payload: float = number(
        0.0, unit="kg", help="load at the end effector, unknown to the model", low=0.0
    )
    payload_variation: float = number(
        0.0,
        help="trial-to-trial payload change, fraction of the last body's mass",
        low=0.0,
        high=1.0,
        high_open=True,
    )
    noise: bool = switch(False, help="5 % position and 10 % velocity sensor noise (ch. 8)")
    seed: int = integer(0, help="seeds noise and payload draws", low=0, high=2**32 - 1)
    integrator: str = word("rk4", ("rk4", "euler"), help="integrator inside each step")
    saturate: bool = switch(True, help="clip commands at the URDF's effort limits")
    initial_error: float = number(0.0, unit="rad", help="added to every joint's start")
    stop_rms: float | None = number(
        None,
        unit="rad",
        help="stop once a trial's RMS error is below this",
        low=0.0,
        low_open=True,
        auto="never",
    )
    memory: str | None = word(
        None,
        help="a law's memory (NPZ of --save-memory) loaded before the first trial",
        auto="none: the law starts afresh",
    )
    friction: bool = switch(
        False, help="the rigid plant gets the URDF's joint damping and Coulomb friction"
    )
    simulator: str = word(
        "pinocchio",
        ("pinocchio", "mujoco"),
        help="what simulates the robot (mujoco: the same URDF in MuJoCo, replearn[mujoco])",
    )
    max_samples: int = integer(MAX_SAMPLES, help="most samples per trial (duration / dt)", low=1)
    keep: str = word(
        KEEP_CHOICES[0],
        KEEP_CHOICES,
        help="whose time series the History keeps: the first, the best (lowest RMS error) and "
        "the last trial (memory that does not grow with the trials), or all; every trial's "
        "figures are kept either way",
    )
    lock_gripper: bool = switch(
        True, help="lock the joints whose names contain 'finger' or 'gripper'"
    )
    lock: tuple[str, ...] = ()
    gains: Mapping[str, Any] = field(default_factory=dict)
    plant: PlantConfig = field(default_factory=PlantConfig)

    def check(self) -> None:
        """The fields beyond one value each: locks, gains, plant, the number of samples."""
        if not self.robot.strip():
            raise ReplearnError("run: the robot is empty; give a name or a URDF path.")
        if not self.controller.strip():
            raise ReplearnError(
                "run: the controller is empty; give a law of `replearn controllers`."
            )
        lock = (self.lock,) if isinstance(self.lock, str) else self.lock
        if not all(isinstance(j, str) and j for j in lock):
            raise ReplearnError(f"run: lock takes joint names; got {self.lock!r}.")
        object.__setattr__(self, "lock", tuple(lock))
        if not isinstance(self.gains, Mapping):
            raise ReplearnError(
                f"run: gains are options by name (e.g. {{'kp': [100, 50]}}); got {self.gains!r}."
            )
        object.__setattr__(self, "gains", {str(k): _plain(v) for k, v in self.gains.items()})
        plant = self.plant
        if isinstance(plant, Mapping):
            plant = PlantConfig(**plant)
        if not isinstance(plant, PlantConfig):
            raise ReplearnError(f"run: plant is a PlantConfig; got {plant!r}.")
        object.__setattr__(self, "plant", plant)
        if self.simulator == "mujoco" and plant.kind != "rigid":
            raise ReplearnError(
                f"run: the MuJoCo plant is a rigid robot; it does not take --{plant.kind}."
            )
        if self.simulator == "mujoco" and self.friction:
            raise ReplearnError(
                "run: --friction is the Pinocchio plant's; MuJoCo reads the URDF's damping "
                "and friction itself."
            )
        if self.friction and plant.kind != "rigid":
            raise ReplearnError(f"run: --friction is for the rigid plant, not --{plant.kind}.")
        self.check_samples()
        # The gains are checked by the law's own options, and kept as it reads them (so
        # "--gain kp=400,200" and gains={"kp": [400, 200]} are the same config).
        every = self.law_options_all()
        if any(o.names() for o in every):
            read = {str(k).strip().replace("-", "_") for k in self.gains}
            object.__setattr__(
                self,
                "gains",
                {k: _plain(getattr(o, k)) for o in every for k in o.names() if k in read},
            )

    def check_samples(self) -> None:
        """Refuse a run of more than ``max_samples`` samples per trial, before any is made."""
        from replearn.scenarios import default_duration

        name = Path(self.robot).stem if self.robot.endswith(".urdf") else self.robot
        duration = self.duration
        if duration is None:
            if self.motion is not None:
                return  # a motion file's own length: checked once it is read
            duration = default_duration(name, self.trajectory, self.plant.kind)
        samples = duration / self.dt
        if samples > self.max_samples:
            raise ReplearnError(
                f"run: {duration:g} s at dt {self.dt:g} s is {samples:.3g} samples per trial, "
                f"above the cap of {self.max_samples}; use a larger dt (--dt) or raise the "
                "cap (--max-samples)."
            )

    def law_options(self) -> Options:
        """The law's options from ``gains`` (the variant for this plant, as the run uses)."""
        return self.law_options_all()[0]

    def law_options_all(self) -> tuple[Options, ...]:
        """The law's options, and its adapter's where it runs over this plant in one."""
        from replearn.controllers.adapters import adapter_options
        from replearn.controllers.registry import controller_class

        kind = plant_type(self.plant.kind)
        law = controller_class(self.controller, kind)
        return adapter_options(law, kind, dict(self.gains))

    # -- JSON and TOML -----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Every field, JSON-able, with the layout's version."""
        out = {"version": CONFIG_VERSION, **super().to_dict()}
        out["lock"] = list(self.lock)
        out["gains"] = dict(self.gains)
        out["plant"] = dataclasses.asdict(self.plant)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunConfig:
        """A config from :meth:`to_dict`'s form (missing fields take their defaults).

        Raises:
            ReplearnError: an unknown field, a newer layout, or a bad value.
        """
        data = dict(data)
        version = data.pop("version", CONFIG_VERSION)
        if version != CONFIG_VERSION:
            raise ReplearnError(
                f"this config has layout version {version}; this replearn reads version "
                f"{CONFIG_VERSION}. Write it again with this version."
            )
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ReplearnError(
                f"run config: unknown field(s) {', '.join(unknown)}; known: "
                f"{', '.join(sorted(known))}."
            )
        if "lock" in data and isinstance(data["lock"], list):
            data["lock"] = tuple(data["lock"])
        return cls(**data)

    def result_dict(self) -> dict[str, Any]:
        """:meth:`to_dict` without the fields that do not change the trials (``keep``)."""
        out = self.to_dict()
        for name in NOT_RESULT_FIELDS:
            out.pop(name)
        return out

    def to_json(self) -> str:
        """The config as JSON text."""
        return json.dumps(self.to_dict(), indent=2)

    def to_toml(self) -> str:
        """The config as TOML text (None fields are left out: they take their defaults)."""
        d = self.to_dict()
        tables = {"gains": d.pop("gains"), "plant": d.pop("plant")}
        lines = [f"{k} = {_toml_value(v)}" for k, v in d.items() if v is not None]
        for name, table in tables.items():
            lines.append(f"\n[{name}]")
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in table.items() if v is not None)
        return "\n".join(lines) + "\n"

    def with_changes(self, **changes: Any) -> RunConfig:
        """A copy with fields changed (checked again).

        ``flexible``, ``constraint``, ``wall`` and ``force`` change the plant.
        """
        plant_keys = {"flexible", "constraint", "wall", "force"}
        flags = {k: changes.pop(k) for k in list(changes) if k in plant_keys}
        if flags:
            current = self.plant.flags()
            if any(k in flags for k in ("flexible", "constraint", "wall")):
                current = {k: v for k, v in current.items() if k == "force"}
            current.update(flags)
            changes["plant"] = PlantConfig.from_flags(**current)
        return dataclasses.replace(self, **changes)


def plant_type(kind: str) -> type:
    """The plant class of a :class:`PlantConfig` kind (to pick a law's variant early)."""
    from replearn.plants.constrained import ConstrainedPlant
    from replearn.plants.contact import ContactPlant
    from replearn.plants.flexible import FlexiblePlant
    from replearn.plants.rigid import RigidPlant

    types = {
        "rigid": RigidPlant,
        "flexible": FlexiblePlant,
        "constraint": ConstrainedPlant,
        "wall": ContactPlant,
    }
    return types[kind]


def _plain(value: Any) -> Any:
    """A gain as JSON keeps it: tuples and arrays as lists, numpy scalars as numbers."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ReplearnError(f"cannot write {value!r} as TOML.")


def load_config(path: str | Path) -> RunConfig:
    """A RunConfig from a TOML or JSON file; a result JSON gives the config it embeds.

    Raises:
        ReplearnError: the file is missing or unreadable, or holds a bad config.
    """
    p = Path(path)
    if not p.is_file():
        raise ReplearnError(f"--config: no file '{p}'; give a .toml or .json run description.")
    text = p.read_text()
    try:
        if p.suffix.lower() == ".toml":
            data: Any = tomllib.loads(text)
        else:
            data = json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise ReplearnError(
            f"--config: '{p}' is not valid {p.suffix[1:].upper()}: {exc}."
        ) from None
    if not isinstance(data, dict):
        raise ReplearnError(f"--config: '{p}' must hold a table of fields.")
    if "config" in data and "trials" in data:  # a result of `replearn run --json`
        if not isinstance(data["config"], dict):
            raise ReplearnError(
                f"--config: '{p}' is a result of a run made without a RunConfig "
                "(replearn.learn from Python); it holds no description to run again."
            )
        data = data["config"]
    return RunConfig.from_dict(data)
