"""The Gymnasium door: scenarios as environments, and policies as controllers.

``handeye_hal.gym.envs`` registers the shipped environments (import it, or name it in the
id: ``gymnasium.make("handeye_hal.gym.envs:handeye/SoftArm-v0")``);
``handeye_hal.gym.env.HandeyeEnv`` wraps any scenario; the ``policy`` controller
(``handeye_hal.gym.policy``) runs a policy callable through the HAL. Extra ``gym``.
"""
