"""A serial kinematic chain: the one forward-kinematics of every arm description.

A DH table (:mod:`.dh`) and a URDF (:mod:`.urdf`) both become a :class:`Chain`: from the
base, a sequence of steps, each a fixed transform ``before``, a joint's motion (a turn
about, or a shift along, its unit ``axis`` by the joint variable; none for a fixed joint)
and a fixed transform ``after``. A URDF joint is ``origin · motion``; a DH row is
``motion_z · Rot_z(θ) · Trans_z(b) · Trans_x(e) · Rot_x(α)`` (a turn or shift about z
commutes with the row's own turn and shift along z).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from handeye_hal.arrays import FloatArray, as_vector

__all__ = ["Chain", "Kind", "Step", "motion"]

Kind = Literal["revolute", "prismatic", "fixed"]


@dataclass(frozen=True)
class Step:
    """One joint of the chain and the link it carries.

    ``before`` and ``after`` are (4, 4) [m]; ``axis`` (3,) is a unit vector in the joint's
    frame; ``lower``/``upper`` its range [rad or m] (±inf where none is given)."""

    joint: str
    kind: Kind
    link: str
    before: FloatArray
    axis: FloatArray
    after: FloatArray
    lower: float = -math.inf
    upper: float = math.inf


def motion(kind: Kind, axis: FloatArray, value: float) -> FloatArray:
    """The joint's motion (4, 4): a turn of ``value`` [rad] about ``axis`` (Rodrigues) or
    a shift of ``value`` [m] along it."""
    transform = np.eye(4)
    if kind == "prismatic":
        transform[:3, 3] = axis * value
    elif kind == "revolute":
        x, y, z = axis
        c, s = math.cos(value), math.sin(value)
        v = 1.0 - c
        transform[:3, :3] = [[c + x * x * v, x * y * v - z * s, x * z * v + y * s],
                             [y * x * v + z * s, c + y * y * v, y * z * v - x * s],
                             [z * x * v - y * s, z * y * v + x * s, c + z * z * v]]
    return transform


@dataclass(frozen=True)
class Chain:
    """An arm as a serial chain of :class:`Step` from its base link."""

    name: str
    base: str
    steps: tuple[Step, ...]

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The movable joints, base to tip."""
        return tuple(s.joint for s in self.steps if s.kind != "fixed")

    @property
    def link_names(self) -> tuple[str, ...]:
        """Every link after the base, base to tip (one per step)."""
        return tuple(s.link for s in self.steps)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def lower(self) -> FloatArray:
        """(n,) [rad or m]"""
        return np.array([s.lower for s in self.steps if s.kind != "fixed"])

    @property
    def upper(self) -> FloatArray:
        """(n,) [rad or m]"""
        return np.array([s.upper for s in self.steps if s.kind != "fixed"])

    def link_frames(self, q: FloatArray | Sequence[float]) -> list[FloatArray]:
        """Each link's frame (4, 4) [m] in the base frame, in :attr:`link_names` order, for
        the joint values ``q`` (n,) [rad or m]."""
        return self.frames_and_axes(q)[0]

    def frames_and_axes(self, q: FloatArray | Sequence[float]
                        ) -> tuple[list[FloatArray], FloatArray]:
        """:meth:`link_frames` and each movable joint's axis in the base frame (n, 3)
        (a revolute joint's turn moves a frame's axes by ``axis × ·``: the Jacobian of an
        orientation, without differencing)."""
        values = iter(as_vector(q, self.n_joints, "q"))
        frames, axes, transform = [], [], np.eye(4)
        for step in self.steps:
            transform = transform @ step.before
            if step.kind != "fixed":
                axes.append(transform[:3, :3] @ step.axis)
                transform = transform @ motion(step.kind, step.axis, float(next(values)))
            transform = transform @ step.after
            frames.append(transform)
        return frames, np.array(axes).reshape(-1, 3)

    def forward(self, q: FloatArray | Sequence[float]) -> FloatArray:
        """The last link's frame (4, 4) [m] in the base frame."""
        return self.link_frames(q)[-1]
