"""The units' plant: set-points in, pressures and angles back out, through the core's
interfaces only (the plant's ``PressureValve``, its ``Robot`` if it has one, and
``Plant.step``).

A plant with encoders (the SoftArm) gets one unit per joint, driving its two tubes
(agonist in sub-index 1, antagonist in 2) and reporting the joint's angle. A plant without
(the soft manipulator's chambers) gets one unit per valve channel: sub-index 1 drives it,
sub-index 2 is unused (read back as 0) and the position value is 0.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator

import numpy as np

from handeye_drivers.can import objects as od
from handeye_drivers.can.node import Node
from handeye_drivers.can.objects import State, StatusBit
from handeye_hal.devices import PressureValve, Robot
from handeye_hal.errors import DeviceInitializationError
from handeye_hal.plant import Plant

__all__ = ["PlantBinding"]


class PlantBinding:
    """The plant a unit serves, seen through its valves and encoders."""

    def __init__(self, plant: Plant) -> None:
        devices = plant.devices
        if devices.valves is None:
            raise DeviceInitializationError("the servo-valve units need a plant with valves")
        self.valves: PressureValve = devices.valves
        self.robot: Robot | None = devices.robot
        self.plant = plant
        if self.robot is not None and self.valves.n_channels != 2 * self.robot.n_joints:
            raise DeviceInitializationError(
                f"expected two valve channels per joint, got {self.valves.n_channels} for "
                f"{self.robot.n_joints} joints")
        self.per_unit = 2 if self.robot is not None else 1
        self.units = self.valves.n_channels // self.per_unit
        """How many units the plant needs (one per joint, or per channel)."""
        self.supply = self.valves.pressure_range[1]

    def activate(self) -> None:
        self.valves.activate()
        if self.robot is not None:
            self.robot.activate()

    def close(self) -> None:
        self.valves.close()
        if self.robot is not None:
            self.robot.close()

    def step(self, nodes: list[Node], period: float) -> list[tuple[Node, int]]:
        """Apply each node's set-points (ACTIVE), hold (DISABLED, HOLD, FAULT with hold)
        or vent (FAULT with vent), then advance the plant by ``period`` [s].

        Returns the (node, sub-index) of every set-point newly clamped to [0, 2047].
        """
        per = self.per_unit
        pressures = np.empty(per * len(nodes))
        current = self.valves.read_pressures().p
        clamped_now = []
        for node in nodes:
            j = node.joint
            for k, sub in ((0, 1), (1, 2))[:per]:
                raw = node.values[(0x6380, sub)]
                clamped = min(max(raw, 0), od.COUNTS)
                flag = StatusBit.CLAMPED_AGONIST if k == 0 else StatusBit.CLAMPED_ANTAGONIST
                if clamped != raw and not node.status_flags & flag:
                    node.status_flags |= flag
                    clamped_now.append((node, sub))
                elif clamped == raw:
                    node.status_flags &= ~flag
                channel = per * j + k
                if node.state == State.ACTIVE:
                    pressures[channel] = od.counts_to_pascal(clamped, self.supply)
                elif node.state == State.FAULT and node.values[(0x2001, 0)] == 1:
                    pressures[channel] = 0.0  # vent
                else:
                    pressures[channel] = current[channel]  # hold
        self.valves.set_pressures(np.clip(pressures, 0.0, self.supply))
        self.plant.step(period)
        return clamped_now

    def read_back(self, nodes: list[Node], operational_only: bool = True
                  ) -> Iterator[tuple[Node, bytes, bytes]]:
        """(node, TPDO1, TPDO2) of every operational node (every node, with
        ``operational_only`` False): the actual pressures with the status word, and the
        position value; the nodes' 0x6381 and 0x6004 are set to them."""
        per = self.per_unit
        pressures = self.valves.read_pressures().p
        angles = self.robot.read_state().q if self.robot is not None else None
        for node in nodes:
            if operational_only and node.nmt != "operational":
                continue
            j = node.joint
            actual = [od.pascal_to_counts(pressures[per * j + k], self.supply)
                      for k in range(per)] + [0] * (2 - per)
            node.values[(0x6381, 1)], node.values[(0x6381, 2)] = actual
            position = od.radians_to_counts(float(angles[j])) if angles is not None else 0
            node.values[(0x6004, 0)] = position
            yield node, struct.pack("<hhH", *actual, node.status()), struct.pack("<i", position)
