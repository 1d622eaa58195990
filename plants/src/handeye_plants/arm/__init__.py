"""Arms from their descriptions: a Denavit–Hartenberg table in simmel's form
(:mod:`.dh`) or a URDF (:mod:`.urdf`), both a serial :class:`~.chain.Chain`, and the
kinematic arm plant built on one (:mod:`.plant`); ``tables/`` holds the shipped DH tables
(OSCAR-6)."""

from handeye_plants.arm.chain import Chain, Step
from handeye_plants.arm.dh import TABLES, DHTable, load_dh, parse_dh
from handeye_plants.arm.plant import ArmPlant
from handeye_plants.arm.urdf import load_urdf

__all__ = ["ArmPlant", "Chain", "DHTable", "Step", "TABLES", "load_dh", "load_urdf",
           "parse_dh"]
