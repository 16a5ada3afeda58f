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
