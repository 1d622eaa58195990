"""The train scene of seed 002: a model train, an overhead camera and a planar robot."""

from handeye_plants.scene.plant import TrainScenePlant, world_to_pixel

__all__ = ["TrainScenePlant", "world_to_pixel"]
