"""A session on a plant in a few lines: for tests and scripts that drive a controller
without a scenario file.

>>> import numpy as np
>>> from handeye_hal.testing import FakeArmPlant, ProportionalJointController
>>> from handeye_hal.types import Reference
>>> plant = FakeArmPlant(joints=2)
>>> session = session_on(plant, ProportionalJointController,
...                      lambda t: Reference(t=t, q=np.array([0.2, -0.1]), dq=np.zeros(2)),
...                      fields=("q", "dq"))
>>> for _ in range(100):
...     record = session.step()
>>> np.round(record.observation.joints.q, 3).tolist()
[0.2, -0.1]
>>> session.rig.close()
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from handeye_hal.controller import Controller
from handeye_hal.perception import Perception
from handeye_hal.plant import Plant
from handeye_hal.references import joint_fields
from handeye_hal.rig import assemble
from handeye_hal.runlog import RunLog
from handeye_hal.session import Session
from handeye_hal.signals import Signal
from handeye_hal.task import Task
from handeye_hal.types import Reference, RigDescription

__all__ = ["ReferenceTask", "session_on"]


class ReferenceTask(Task):
    """A task that only wants: ``reference(t)`` from a function of time [s]; it judges
    nothing and has no metrics.

    ``fields`` declares what the references carry: joint slots by name (``"q"``, ``"dq"``,
    ``"ddq"``, in the rig's joint shape [rad]) or whole declarations (:class:`Signal`).
    """

    def __init__(self, reference: Callable[[float], Reference],
                 fields: Sequence[str | Signal] = ("q",)) -> None:
        self._reference = reference
        self._fields = tuple(fields)

    def reference_fields(self) -> tuple[Signal, ...]:
        joints = {s.name: s for s in joint_fields(self.rig)}
        return tuple(joints[f] if isinstance(f, str) else f for f in self._fields)

    def reference(self, t: float) -> Reference:
        return self._reference(t)

    def metrics(self, log: RunLog) -> dict[str, float]:
        return {}


def session_on(plant: Plant, make_controller: Callable[[RigDescription], Controller],
               reference: Callable[[float], Reference] | Task, period: float = 0.02, *,
               fields: Sequence[str | Signal] = ("q",), perception: Perception | None = None,
               seed: int = 0) -> Session:
    """A :class:`Session` on ``plant`` (as it is: not reset) with the controller
    ``make_controller(description)`` following ``reference`` (a task, or a function of
    time for a :class:`ReferenceTask` declaring ``fields``); streams from scenario seed
    ``seed``. Close it with ``session.rig.close()`` (which closes the plant too)."""
    task = reference if isinstance(reference, Task) else ReferenceTask(reference, fields)
    rig = assemble(plant, plant.devices, perception or Perception(), period,
                   make_controller, lambda: task, seed)
    return Session(rig, period)
