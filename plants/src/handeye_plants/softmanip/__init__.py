"""The soft continuum manipulator of seed 003: three chambers, a tip camera, a LEGO scene."""

from handeye_plants.softmanip.plant import SoftManipulatorPlant

__all__ = ["SoftManipulatorPlant"]
