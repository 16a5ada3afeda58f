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
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from replearn.controllers.adapters import adapter_options
from replearn.controllers.registry import controller_class
from replearn.errors import ReplearnError
from replearn.fileio import as_path, did_you_mean, parse_json, parse_toml, read_text, toml_value
from replearn.model.robot import Robot
from replearn.options import Options, integer, joints, number, switch, word
from replearn.scenarios import (
    KINDS,
    PLANT_KEYS,
    WRAPPERS,
    Setup,
    chosen_kind,
    default_duration,
    plant_kind,
)

#: the version of the config's layout, written into every config. Version 1 is replearn
#: 0.1's: read as version 2 with the defaults of 0.1 where they changed (:func:`_from_v1`).
CONFIG_VERSION = 2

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

    The kinds, their flags and what each builds are :data:`replearn.scenarios.kinds.KINDS`.
    The spec is read once, when the config is made: :attr:`parsed` is its typed form.

    Attributes:
        kind: 'rigid', 'flexible', 'constraint' or 'wall'.
        spec: the wrapper's text (:data:`replearn.scenarios.grammar.GRAMMAR`):
            ``1e4,0.1`` for flexible joints, ``plane:z=0.30`` for a constraint, ``x>0.7``
            for a wall; empty for a rigid robot.
        force: the desired contact force on a constraint or a wall, N (None: the
            scenario's default, 0 N on a constraint and 10 N on a wall).
        parsed: the spec read by its kind's grammar (a JointsSpec, a (Surface, frame) or a
            (Wall, frame)); None for a rigid robot. Not part of the config's text.
    """

    kind: str = "rigid"
    spec: str = ""
    force: float | None = None
    parsed: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str):
            raise ReplearnError(
                f"a plant's kind is a word ({', '.join(KINDS)}); got {self.kind!r:.60}."
            )
        kind = plant_kind(self.kind)
        if not isinstance(self.spec, str):
            raise ReplearnError(f"a plant's spec is text (e.g. 'plane:z=0.30'); got {self.spec!r}.")
        if kind.parse is None:
            if self.spec:
                raise ReplearnError(
                    f"a rigid plant takes no spec; got '{self.spec}' (add "
                    f"{', '.join(str(KINDS[k].flag) for k in WRAPPERS)})."
                )
        elif not self.spec.strip():
            raise ReplearnError(f"{kind.flag} needs a value (it is empty); e.g. {kind.example}.")
        else:
            object.__setattr__(self, "parsed", kind.parse(self.spec))
        if self.force is not None:
            chosen_kind({self.kind: self.spec or None}, self.force)
            if isinstance(self.force, bool) or not isinstance(self.force, int | float):
                raise ReplearnError(f"--force is a number of N; got {self.force!r}.")
            if not math.isfinite(self.force) or self.force < 0:
                raise ReplearnError(f"--force must be a finite force >= 0 N; got {self.force}.")
            object.__setattr__(self, "force", float(self.force))

    @property
    def plant_class(self) -> type:
        """The plant class this kind makes (to pick a law's variant before building)."""
        return KINDS[self.kind].plant

    @classmethod
    def from_flags(cls, force: float | None = None, **specs: str | None) -> PlantConfig:
        """The plant of ``--flexible``, ``--constraint``, ``--wall`` (``specs``) and ``--force``."""
        unknown = sorted(set(specs) - set(WRAPPERS))
        if unknown:
            raise ReplearnError(
                f"unknown plant keyword(s) {', '.join(unknown)}; use {', '.join(PLANT_KEYS)}."
            )
        kind, spec = chosen_kind(dict(specs), force)
        return cls(kind, "" if spec is None else str(spec), force)

    def flags(self) -> dict[str, Any]:
        """The keyword form: ``{"flexible": ...}`` or ``{"constraint": ..., "force": ...}``."""
        out: dict[str, Any] = {}
        if self.kind != "rigid":
            out[self.kind] = self.spec
        if self.force is not None:
            out["force"] = self.force
        return out

    def to_dict(self) -> dict[str, Any]:
        """The JSON and TOML form: kind, spec, force."""
        return {"kind": self.kind, "spec": self.spec, "force": self.force}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PlantConfig:
        """A plant from :meth:`to_dict`'s form (a config's ``[plant]`` table).

        Raises:
            ReplearnError: an unknown key (with the close one), or a bad value.
        """
        known = ("kind", "spec", "force")
        for key in data:
            if key not in known:
                raise ReplearnError(
                    f"run config: [plant] has no key {str(key)!r:.60}.{did_you_mean(key, known)} "
                    f"It takes {', '.join(known)}."
                )
        return cls(**{str(k): v for k, v in data.items()})

    def build(
        self, robot: Robot, trajectory: str = "auto", duration: float | None = None,
        dt: float = 1e-3,
    ) -> Setup:  # fmt: skip
        """The plant and its reference on ``robot`` (the kind's builder, with the parsed spec)."""
        return KINDS[self.kind].build(robot, self.parsed, self.force, trajectory, duration, dt)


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
    compiled: str = word("auto", ("auto", "on", "off"), help="one compiled call per trial where "
        "the law's command is PD plus a table (auto: where that is the Python trial to the bit "
        "and a C++ compiler is there; on: within rounding too; off: never)")  # fmt: skip
    initial_error: float = number(0.0, unit="rad", help="added to every joint's start")
    stop_rms: float | None = number(
        None,
        unit="rad",
        help="stop once a trial's RMS error is below this",
        low=0.0,
        low_open=True,
        auto="never",
    )
    supervise: bool = switch(
        True,
        help="after a trial that got worse, go back to the best trial's memory and lower the "
        "law's learning gain; after a divergence, go on without learning (off: the law as "
        "given)",
    )
    memory: str | None = word(
        None,
        help="a law's memory (NPZ of --save-memory) loaded before the first trial",
        auto="none: the law starts afresh",
    )
    friction: bool = switch(
        False, help="the rigid plant gets the URDF's joint damping and Coulomb friction"
    )
    # -- the true robot's differences from its URDF (plant side: the model keeps the URDF) --
    perturb: float = number(
        0.0,
        help="random change of each body of the true robot (mass, centre, inertia together, "
        "kept physical): every mass and moment times 1 +- at most this",
        low=0.0,
        high=0.9,
    )
    robot_seed: int | None = integer(
        None, help="seeds the true robot's perturb", low=0, high=2**32 - 1, auto="seed"
    )
    tool: str | None = word(
        None,
        help="a tool on the true robot that the model lacks: MASS[:c=X,Y,Z][:i=IXX,IYY,IZZ"
        "[,IXY,IXZ,IYZ]][:frame=NAME] (kg, m, kg m^2 about its centre)",
        auto="none",
    )
    remove_tool: str | None = word(
        None,
        help="a link the true robot lacks with all below it (fixed or locked), the model "
        "keeps: e.g. panda_hand",
        auto="none",
    )
    joint_friction: str | None = word(
        None,
        help="joint friction of the true robot: panda (Gaz et al. 2019), coulomb:fc=F[:fv="
        "F_V][:vs=V_S] or sigmoid:fc=F:s=S[:offset=O][:fv=F_V] (a value or one per joint)",
        auto="none",
    )
    armature: float | tuple[float, ...] | None = joints(
        None,
        unit="kg m^2",
        help="rotor inertia reflected to each joint of the true robot (added to M's diagonal)",
        low=0.0,
        low_open=False,
        auto="none",
    )
    measure_delay: int = integer(
        0, unit="samples", help="the controller reads the sensors this late", low=0, high=1000
    )
    command_delay: int = integer(
        0, unit="samples", help="the command reaches the motors this late", low=0, high=1000
    )
    encoder_resolution: float = number(
        0.0, unit="rad", help="measured positions rounded to a multiple of this (0: exact)", low=0.0
    )
    # -- end of the true robot's differences --------------------------------------------------
    known_delay: int = integer(
        0,
        unit="samples",
        help="the law is told its readings arrive this late: it is given the desired motion "
        "this late, so the true motion follows it (the robot's measure delay; 0: none)",
        low=0,
        high=1000,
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
        if not isinstance(lock, list | tuple) or not all(isinstance(j, str) and j for j in lock):
            raise ReplearnError(
                f'run: lock takes joint names (a list of text, e.g. ["panda_joint7"]); got '
                f"{self.lock!r:.60}."
            )
        object.__setattr__(self, "lock", tuple(lock))
        if not isinstance(self.gains, Mapping):
            raise ReplearnError(
                f"run: gains are options by name (e.g. {{'kp': [100, 50]}}); got {self.gains!r}."
            )
        object.__setattr__(self, "gains", {str(k): _plain(v) for k, v in self.gains.items()})
        plant = self.plant
        if isinstance(plant, Mapping):
            plant = PlantConfig.from_dict(plant)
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
        self.check_differences(plant)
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

    def check_differences(self, plant: PlantConfig) -> None:
        """The true robot's differences: their text read, and the plants that take them."""
        from replearn.scenarios.grammar import parse_friction, parse_tool

        if self.tool is not None:
            parse_tool(self.tool)
        if self.remove_tool is not None and not self.remove_tool.strip():
            raise ReplearnError("run: remove_tool is empty; give a link's name (panda_hand).")
        if self.joint_friction is not None:
            parse_friction(self.joint_friction)
            if self.friction:
                raise ReplearnError(
                    "run: --friction (the URDF's) and --joint-friction are two frictions; "
                    "choose one."
                )
            if plant.kind != "rigid" or self.simulator != "pinocchio":
                raise ReplearnError("run: --joint-friction is for the rigid Pinocchio plant.")
        if self.armature is not None and plant.kind == "flexible":
            raise ReplearnError(
                "run: a flexible plant has its motors' inertia already (--flexible K,J); drop "
                "--armature."
            )
        changed = ("perturb", "tool", "remove_tool", "armature")
        bodies = [name for name in changed if getattr(self, name)]
        if bodies and self.simulator != "pinocchio":
            raise ReplearnError(
                f"run: MuJoCo simulates the URDF as it is; {', '.join(bodies)} are the "
                "Pinocchio plant's."
            )

    def check_samples(self) -> None:
        """Refuse a run of more than ``max_samples`` samples per trial, before any is made."""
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

    def input_files(self) -> dict[str, str]:
        """The files this run reads, by flag: the motion, the memory, URDFs given as paths.

        What an output of the run must not be (:func:`replearn.runs.outputs.refuse_clashes`).
        """
        out = {}
        for flag, name in (("--motion", self.motion), ("--memory", self.memory)):
            if name is not None:
                out[flag] = name
        for flag, name in (("the robot", self.robot), ("--model", self.model)):
            try:
                if name is not None and Path(name).is_file():
                    out[flag] = name
            except (OSError, ValueError):  # not a name a file can have: a robot's name
                pass
        return out

    def law_options(self) -> Options:
        """The law's options from ``gains`` (the variant for this plant, as the run uses)."""
        return self.law_options_all()[0]

    def law_options_all(self) -> tuple[Options, ...]:
        """The law's options, and its adapter's where it runs over this plant in one."""
        kind = self.plant.plant_class
        law = controller_class(self.controller, kind)
        return adapter_options(law, kind, dict(self.gains))

    # -- JSON and TOML -----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Every field, JSON-able, with the layout's version."""
        out = {"version": CONFIG_VERSION, **super().to_dict()}
        out["lock"] = list(self.lock)
        out["gains"] = dict(self.gains)
        out["plant"] = self.plant.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunConfig:
        """A config from :meth:`to_dict`'s form (missing fields take their defaults).

        Raises:
            ReplearnError: an unknown field, a newer layout, or a bad value.
        """
        if not isinstance(data, Mapping):
            raise ReplearnError(
                "run config: a config is a table of fields (a dict such as "
                f"{{'trials': 5}}); got {type(data).__name__} {data!r:.60}."
            )
        data = dict(data)
        version = data.pop("version", CONFIG_VERSION)
        if isinstance(version, bool) or not isinstance(version, int):
            raise ReplearnError(
                f"run config: version is the whole number {CONFIG_VERSION} (the layout's), "
                f"not {version!r:.40}; write version = {CONFIG_VERSION}."
            )
        if version not in (1, CONFIG_VERSION):
            raise ReplearnError(
                f"this config has layout version {version}; this replearn reads versions 1 "
                f"and {CONFIG_VERSION}. Write it again with this version."
            )
        cls._refuse_unknown(data, "unknown field")
        if version == 1:
            data = _from_v1(data)
        if "lock" in data and isinstance(data["lock"], list):
            data["lock"] = tuple(data["lock"])
        return cls(**data)

    @classmethod
    def _refuse_unknown(cls, names: Mapping[str, Any], what: str, extra: tuple = ()) -> None:
        """A ReplearnError for the first name that is not a field (with the close ones)."""
        known = sorted({f.name for f in dataclasses.fields(cls)} | set(extra))
        for name in names:
            if name not in known:
                raise ReplearnError(
                    f"run config: {what} {str(name)!r:.60}.{did_you_mean(name, known)} Known: "
                    f"{', '.join(known)}."
                )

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
        lines = [f"{k} = {toml_value(v)}" for k, v in d.items() if v is not None]
        for name, table in tables.items():
            lines.append(f"\n[{name}]")
            lines.extend(f"{k} = {toml_value(v)}" for k, v in table.items() if v is not None)
        return "\n".join(lines) + "\n"

    def with_changes(self, **changes: Any) -> RunConfig:
        """A copy with fields changed (checked again).

        ``flexible``, ``constraint``, ``wall`` and ``force`` change the plant.
        """
        self._refuse_unknown(changes, "no field", tuple(PLANT_KEYS))
        model = changes.get("model", self.model)
        if "model_error" in changes and model is not None:
            raise ReplearnError(
                f"model_error (--model-error) {changes['model_error']} is not used with model "
                f"(--model) {model}: the controller's model is that robot as its URDF gives it; "
                "drop one of them."
            )
        flags = {k: changes.pop(k) for k in list(changes) if k in PLANT_KEYS}
        if flags:
            current = self.plant.flags()
            if any(k in flags for k in WRAPPERS):
                current = {k: v for k, v in current.items() if k == "force"}
            current.update(flags)
            changes["plant"] = PlantConfig.from_flags(**current)
        return dataclasses.replace(self, **changes)


def _from_v1(data: dict[str, Any]) -> dict[str, Any]:
    """A version-1 config (replearn 0.1) with 0.1's defaults where they have changed since.

    So that a result written by 0.1 runs again to the same trials (``--config OLD.json``):
    no supervisor (it did not exist), and a law whose Q-filter is now on by default runs
    without it, unless the config sets it or has noise (which switched it on then too).
    """
    out = dict(data)
    out.setdefault("supervise", False)
    name = str(out.get("controller", DEFAULT_CONTROLLER))
    gains = dict(out.get("gains") or {})
    try:
        law = controller_class(name)
    except ReplearnError:
        return out  # an unknown law is refused when the config is made, as any other
    field = {f.name: f for f in dataclasses.fields(law.Options)}.get("qfilter")
    if field is not None and field.default is None and not out.get("noise"):
        gains.setdefault("qfilter", 0.0)
        out["gains"] = gains
    return out


def plant_type(kind: str) -> type:
    """The plant class of a :class:`PlantConfig` kind (to pick a law's variant early)."""
    return plant_kind(kind).plant


def _plain(value: Any) -> Any:
    """A gain as JSON keeps it: tuples and arrays as lists, numpy scalars as numbers."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def load_config(path: str | Path) -> RunConfig:
    """A RunConfig from a TOML or JSON file (by its suffix); a result JSON gives its config.

    The file is read as UTF-8 (with or without a byte-order mark), within the size cap of
    :mod:`replearn.fileio` (64 MB; ``REPLEARN_MAX_CONFIG_MB`` raises it).

    Raises:
        ReplearnError: not a path, the file is missing, too large, not UTF-8, not .toml or
            .json, not valid TOML or JSON (its line), or holds a bad config.
    """
    p = as_path(path, "--config")
    where = f"--config {p}"
    suffix = p.suffix.lower()
    if suffix not in (".toml", ".json"):
        raise ReplearnError(
            f"{where}: a config is TOML or JSON by its suffix (.toml, .json); got "
            f"'{p.suffix or 'no suffix'}'. Rename it, or write it with `replearn run ... --json`."
        )
    text = read_text(p, "--config", "config", "give a .toml or .json run description")
    data = parse_toml(text, where) if suffix == ".toml" else parse_json(text, where)
    if not isinstance(data, dict):
        raise ReplearnError(f"{where}: must hold a table of fields (e.g. trials = 5).")
    if "config" in data and "trials" in data:  # a result of `replearn run --json`
        if not isinstance(data["config"], dict):
            raise ReplearnError(
                f"{where}: a result of a run made without a RunConfig (replearn.learn from "
                "Python); it holds no description to run again."
            )
        data = data["config"]
    try:
        return RunConfig.from_dict(data)
    except ReplearnError as exc:
        raise ReplearnError(f"{where}: {' '.join(str(exc).split())}") from None
