"""The OSCAR-6 plant: kinematic arm, interruptible trajectory controller, eye-in-hand camera.

``forward_kinematics(q) -> (4, 4)`` gives ``T_base_tool`` [m] for the six joint angles.
"""

from handeye_plants.oscar.kinematics import forward_kinematics, inverse_kinematics, tool_pose
from handeye_plants.oscar.plant import OscarPlant

__all__ = ["OscarPlant", "forward_kinematics", "inverse_kinematics", "tool_pose"]
