"""The SoftArm's muscle law as a plain Python force callback: the benchmark's baseline.

The same torques as the symbolic user function of
:meth:`handeye_plants.softarm.model.ArmModel._symbolic_force`, term for term, evaluated in
Python at every integrator stage (``SoftArmPlant(force_law="python")``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from handeye_plants.softarm.model import ArmModel

__all__ = ["python_force"]


def python_force(model: ArmModel) -> Callable[..., list[float]]:
    """The force callback of ``model`` (reads its inputs as :meth:`ArmModel.set_inputs`
    writes them)."""
    from handeye_plants.softarm.model import END_STOP_MARGIN  # model imports this module

    law, n = model.law, model.n
    ratio = (model.radius / model.tube_length).tolist()
    radius = model.radius.tolist()
    limit = (model.half_range + END_STOP_MARGIN).tolist()
    damping, stop_k = model.damping.tolist(), model.stop_stiffness.tolist()
    w_low, w_mid = 1.0 - law.eps_max, 1.0 - law.eps0
    inputs = model._inputs  # (2n, 4), rewritten by set_inputs every period

    def force(mbs: Any, t: float, itemNumber: int, q: Any, q_t: Any) -> list[float]:
        s = t - model._t0
        out = []
        for i in range(n):
            x = ratio[i] * q[i]
            tension = []
            for k, w in ((2 * i, w_mid - x), (2 * i + 1, w_mid + x)):
                target, delta, t_ramp, rate = inputs[k]
                scale = (target + delta * math.exp(min((t_ramp - s) * model._inv_tau, 0.0))
                         + rate * min(s - t_ramp, 0.0))
                w = min(max(w, w_low), 1.0)
                tension.append(scale * (law.a * w * w - law.b))
            stop = max(q[i] - limit[i], 0.0) + min(q[i] + limit[i], 0.0)
            out.append(radius[i] * (tension[0] - tension[1]) - damping[i] * q_t[i]
                       - stop_k[i] * stop)
        return out

    return force
