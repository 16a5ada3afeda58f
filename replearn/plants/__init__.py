from replearn.plants.base import Measurement, Plant
from replearn.plants.rigid import RigidPlant

__all__ = ["Measurement", "Plant", "RigidPlant"]
