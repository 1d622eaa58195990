"""OSCAR-6 kinematics from the Denavit-Hartenberg table 3.1 of the thesis.

======  =========  ========  =========
joint   b [m]      e [m]     α [deg]
======  =========  ========  =========
1       0.46       0         −90
2       0          0.51      0
3       0          0         90
4       0.50       0         −90
5       0          0         90
6       0.21       0         0
======  =========  ========  =========

θ is the variable of every joint (standard DH: ``Rz(θ)·Tz(b)·Tx(e)·Rx(α)``). Joints 1-3
position the hand; joint 5 keeps the camera looking straight down
(θ5 = π − θ2 − θ3, with θ4 = θ6 = 0 fixed), section 3.2.1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.optimize import least_squares

from handeye_hal.arrays import FloatArray, as_vector

__all__ = ["DH", "camera_down", "forward_kinematics", "inverse_kinematics", "link_frames",
           "tool_pose"]

DH = np.array([  # b (offset along z), e (length along x), alpha
    [0.46, 0.00, -math.pi / 2],
    [0.00, 0.51, 0.0],
    [0.00, 0.00, math.pi / 2],
    [0.50, 0.00, -math.pi / 2],
    [0.00, 0.00, math.pi / 2],
    [0.21, 0.00, 0.0],
])


def _link(theta: float, b: float, e: float, alpha: float) -> FloatArray:
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, e * ct],
                     [st, ct * ca, -ct * sa, e * st],
                     [0.0, sa, ca, b],
                     [0.0, 0.0, 0.0, 1.0]])


def forward_kinematics(q: FloatArray) -> FloatArray:
    """``T_base_tool``, shape (4, 4) [m], for the six joint angles ``q`` (6,) [rad].

    >>> T = forward_kinematics(np.zeros(6))
    >>> np.round(T[:3, 3], 3).tolist()
    [0.51, 0.0, 1.17]
    """
    return link_frames(q)[-1]


def link_frames(q: FloatArray) -> list[FloatArray]:
    """Each link's frame ``T_base_link_i`` (4, 4) [m], i = 1..6, for the six joint angles
    ``q`` (6,) [rad]; the last is the tool's."""
    q = as_vector(q, 6, "q")
    frames, transform = [], np.eye(4)
    for angle, (b, e, alpha) in zip(q, DH, strict=True):
        transform = transform @ _link(float(angle), b, e, alpha)
        frames.append(transform)
    return frames


def camera_down(q123: FloatArray) -> FloatArray:
    """All six angles [rad] for the controlled joints (θ1, θ2, θ3), camera looking down."""
    q1, q2, q3 = as_vector(q123, 3, "q123")
    return np.array([q1, q2, q3, 0.0, math.pi - q2 - q3, 0.0])


def tool_pose(q123: FloatArray) -> FloatArray:
    """``T_base_tool`` (4, 4) for the controlled joints, camera looking down."""
    return forward_kinematics(camera_down(q123))


def inverse_kinematics(position: FloatArray | Sequence[float],
                       guess: FloatArray | None = None) -> FloatArray:
    """(θ1, θ2, θ3) [rad] putting the tool (camera looking down) at ``position`` (3,) [m].

    The default start is elbow up (θ2 = −0.8, θ3 = 2.6), which finds the elbow-up
    solution; raises
    ``ValueError`` when the position is out of reach (residual above 1 mm).
    """
    target = as_vector(position, 3, "position")
    start = np.array([math.atan2(target[1], target[0]), -0.8, 2.6]) if guess is None else guess
    fit = least_squares(lambda q: tool_pose(q)[:3, 3] - target, start, xtol=1e-12,
                        ftol=1e-12)
    if np.linalg.norm(fit.fun) > 1e-3:
        raise ValueError(f"position {target.tolist()} m is out of reach")
    q = fit.x
    q[0] = (q[0] + math.pi) % (2 * math.pi) - math.pi
    return q
