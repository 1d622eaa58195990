"""The SoftArm plant: a Bridgestone FAS-501 rubbertuator arm simulated in exudyn.

See ``docs/plants/softarm.md`` for every parameter, its value, unit and source.
"""

from handeye_plants.softarm.plant import SoftArmPlant

__all__ = ["SoftArmPlant"]
