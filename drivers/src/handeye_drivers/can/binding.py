"""The units' plant: set-points in, pressures and angles back out, through the core's
interfaces only (the plant's ``PressureValve`` and ``Robot``, and ``Plant.step``)."""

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
        if devices.valves is None or devices.robot is None:
            raise DeviceInitializationError("the servo-valve units need a plant with valves "
                                            "and encoders")
        self.valves: PressureValve = devices.valves
        self.robot: Robot = devices.robot
        self.plant = plant
        if self.valves.n_channels != 2 * self.robot.n_joints:
            raise DeviceInitializationError(
                f"expected two valve channels per joint, got {self.valves.n_channels} for "
                f"{self.robot.n_joints} joints")
        self.supply = self.valves.pressure_range[1]

    def activate(self) -> None:
        self.valves.activate()
        self.robot.activate()

    def close(self) -> None:
        self.valves.close()
        self.robot.close()

    def step(self, nodes: list[Node], period: float) -> list[tuple[Node, int]]:
        """Apply each node's set-points (ACTIVE), hold (DISABLED, HOLD, FAULT with hold)
        or vent (FAULT with vent), then advance the plant by ``period`` [s].

        Returns the (node, sub-index) of every set-point newly clamped to [0, 2047].
        """
        pressures = np.empty(2 * len(nodes))
        current = self.valves.read_pressures().p
        clamped_now = []
        for node in nodes:
            j = node.joint
            for k, sub in ((0, 1), (1, 2)):
                raw = node.values[(0x6380, sub)]
                clamped = min(max(raw, 0), od.COUNTS)
                flag = StatusBit.CLAMPED_AGONIST if k == 0 else StatusBit.CLAMPED_ANTAGONIST
                if clamped != raw and not node.status_flags & flag:
                    node.status_flags |= flag
                    clamped_now.append((node, sub))
                elif clamped == raw:
                    node.status_flags &= ~flag
                if node.state == State.ACTIVE:
                    pressures[2 * j + k] = od.counts_to_pascal(clamped, self.supply)
                elif node.state == State.FAULT and node.values[(0x2001, 0)] == 1:
                    pressures[2 * j + k] = 0.0  # vent
                else:
                    pressures[2 * j + k] = current[2 * j + k]  # hold
        self.valves.set_pressures(np.clip(pressures, 0.0, self.supply))
        self.plant.step(period)
        return clamped_now

    def read_back(self, nodes: list[Node]) -> Iterator[tuple[Node, bytes, bytes]]:
        """(node, TPDO1, TPDO2) of every operational node: the actual pressures with the
        status word, and the position value."""
        pressures = self.valves.read_pressures().p
        angles = self.robot.read_state().q
        for node in nodes:
            if node.nmt != "operational":
                continue
            j = node.joint
            actual = [od.pascal_to_counts(pressures[2 * j + k], self.supply) for k in (0, 1)]
            node.values[(0x6381, 1)], node.values[(0x6381, 2)] = actual
            position = od.radians_to_counts(float(angles[j]))
            node.values[(0x6004, 0)] = position
            yield node, struct.pack("<hhH", *actual, node.status()), struct.pack("<i", position)
