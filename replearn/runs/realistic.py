"""The true robot of a run as it differs from its URDF: the plant-side options of a RunConfig.

``perturb`` (with ``robot_seed``), ``remove_tool``, ``tool``, ``armature`` and
``joint_friction`` change the plant's robot or its joints; the controller's model (the
nominal robot) is made from the URDF before any of them and never sees them. The sensor
and loop timing options (``measure_delay``, ``command_delay``, ``encoder_resolution``)
are the trial's (:class:`~replearn.runs.simulate.TrialSettings`). docs/readings.md says
how each keeps the robot physical.
"""

from __future__ import annotations

from replearn.model.differences import perturbed, with_armature, with_tool, without_subtree
from replearn.plants.base import Plant
from replearn.plants.friction import JointFrictionPlant
from replearn.runs.config import RunConfig
from replearn.scenarios.grammar import parse_friction, parse_tool


def true_plant(plant: Plant, config: RunConfig) -> Plant:
    """The plant with the true robot's differences of ``config`` (the same plant if none).

    In this order: the URDF's tool removed, the bodies perturbed, the tool added, the
    armature added, then the joint friction around the rigid robot.
    """
    robot = changed = plant.robot
    if config.remove_tool is not None:
        changed, _ = without_subtree(changed, config.remove_tool)
    if config.perturb:
        seed = config.seed if config.robot_seed is None else config.robot_seed
        changed = perturbed(changed, config.perturb, seed)
    if config.tool is not None:
        changed = with_tool(changed, parse_tool(config.tool))
    if config.armature is not None:
        changed = with_armature(changed, config.armature)
    if changed is not robot:
        plant = plant.with_robot(changed)
    if config.joint_friction is not None:
        plant = JointFrictionPlant(plant.robot, parse_friction(config.joint_friction))
    return plant


def _samples(k: int) -> str:
    return f"{k} sample{'' if k == 1 else 's'}"


def differences(config: RunConfig) -> tuple[str, ...]:
    """How the true robot and its loop differ from the URDF and the law: one clause each.

    In :func:`true_plant`'s order, then the payload, the URDF's friction, the loop's delays and
    encoder, and what the law is told of the delay (``--known-delay``); () for none. The
    header of ``replearn run`` and the JSON's ``resolved.differences``.
    """
    c = config
    out = []
    if c.remove_tool is not None:
        out.append(f"without {c.remove_tool} (and what is below it)")
    if c.perturb:
        seed = c.seed if c.robot_seed is None else c.robot_seed
        out.append(f"bodies perturbed {c.perturb:g} (seed {seed})")
    if c.tool is not None:
        mass, _, rest = c.tool.partition(":")
        out.append(f"a tool of {mass} kg{f' ({rest})' if rest else ''} the model lacks")
    if c.armature is not None:
        values = c.armature if isinstance(c.armature, tuple) else (c.armature,)
        out.append(f"armature {','.join(f'{a:g}' for a in values)} kg m^2")
    if c.joint_friction is not None:
        out.append(f"joint friction {c.joint_friction}")
    if c.payload:
        out.append(f"a payload of {c.payload:g} kg")
    if c.payload_variation:
        out.append(f"its last body's mass varying by +-{c.payload_variation:.0%} from trial 2")
    if c.friction:
        out.append("the URDF's joint damping and friction")
    if c.measure_delay:
        out.append(f"sensors read {_samples(c.measure_delay)} late")
    if c.command_delay:
        out.append(f"commands {_samples(c.command_delay)} late")
    if c.encoder_resolution:
        out.append(f"encoders of {c.encoder_resolution:g} rad")
    if c.known_delay:
        out.append(f"the law told its readings are {_samples(c.known_delay)} late (--known-delay)")
    return tuple(out)
