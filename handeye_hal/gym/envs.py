"""The registered environments: the shipped plants with their tasks (docs/gymnasium.md).

* ``handeye/SoftArm-v0``: the SoftArm's j2 follows 30°·sin(t); action: the two tube
  pressures [Pa]; reward: −|θd − θ| [rad].
* ``handeye/OscarReach-v0``: OSCAR-6 grasps discs on the table; action: θ1-θ3 set-points
  [rad]; reward: −‖hand − grasp point‖ [m].
* ``handeye/TrainTracking-v0``: the train scene's planar robot; action: the hand's (x1, x2,
  φ) set-points; reward: −‖hand − waggon‖ [m].
* ``handeye/SoftManipulator-v0``: the soft manipulator's five image targets to the
  centre in turn; action: the three chamber pressures [Pa]; reward: −the active target's
  distance from the centre [px].

Each is ``HandeyeEnv`` over a scenario table (the shipped scenario of the same
experiment, without its controller); ``gymnasium.make(id, overrides=[...])`` changes it
as ``--set`` would.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym

__all__ = ["SCENARIOS"]

SCENARIOS: dict[str, dict[str, Any]] = {
    "handeye/SoftArm-v0": {
        "name": "gym-softarm", "duration": 5 * 2 * math.pi, "period": 0.02,
        "plant": {"name": "softarm", "joints": 1},
        "controller": {"name": "pid"},
        "task": {"name": "joint-trajectory", "joint": 0, "amplitude": math.radians(30),
                 "period": 2 * math.pi},
    },
    "handeye/OscarReach-v0": {
        "name": "gym-oscar-reach", "duration": 200.0, "period": 0.04,
        "plant": {"name": "oscar"},
        "controller": {"name": "eye-in-hand"},
        "task": {"name": "oscar-positioning", "goals": 20, "steps": 3,
                 "grasp_height": 0.30},
        "perception": {"object": {"name": "blob"}},
    },
    "handeye/TrainTracking-v0": {
        "name": "gym-train-tracking", "duration": 60.0, "period": 0.04,
        "plant": {"name": "train-scene", "speed": 0.6},
        "controller": {"name": "kalman-tracking"},
        "task": {"name": "train-tracking"},
        "perception": {"target": {"name": "blob", "channel": 0},
                       "lamp": {"name": "blob", "channel": 2}},
    },
    "handeye/SoftManipulator-v0": {
        "name": "gym-soft-manipulator", "duration": 60.0, "period": 0.05,
        "plant": {"name": "soft-manipulator"},
        "controller": {"name": "open-loop"},
        "task": {"name": "soft-point-to-point", "tolerance": 10.0, "timeout": 12.0},
        "perception": {"scene": {"name": "template", "targets": [
            [-110.0, -90.0], [100.0, -100.0], [120.0, 90.0], [-100.0, 110.0],
            [20.0, -10.0]]}},
    },
}

for _id, _scenario in SCENARIOS.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point="handeye_hal.gym.env:HandeyeEnv",
                     kwargs={"scenario": _scenario})
