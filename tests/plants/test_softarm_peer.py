"""The MuJoCo peer of benchmarks/softarm_peer.py simulates the same arm as the exudyn plant."""

import shutil
import sys

import numpy as np
import pytest

from handeye_plants.softarm.rubber import RubberEffects
from handeye_plants.softarm.valves import ValveSegment

from ..conftest import REPO

pytest.importorskip("mujoco", reason="MuJoCo is a test extra: pip install -e './plants[test]'")
pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="the MuJoCo peer compiles its force callback with cc")

sys.path.insert(0, str(REPO / "benchmarks"))
from peers.softarm_mujoco import MujocoArm  # noqa: E402
from softarm_peer import (  # noqa: E402
    MEAN_PRESSURE,
    PERIOD,
    RATE_LIMIT,
    TAU,
    drive,
    exudyn_arm,
    programme,
)


def both(joints, setpoints, effects=None, step=1e-3):
    exudyn = exudyn_arm(joints, step, "RK44")
    mujoco = MujocoArm(exudyn_arm(joints, step, "RK44"), step=step)
    try:
        return drive(exudyn, setpoints, effects)[0], drive(mujoco, setpoints, effects)[0]
    finally:
        mujoco.close()


def test_both_models_rest_at_the_same_static_equilibrium():
    # j2 and j3 bent by unequal pairs, held for 10 s without the slow rubber effects: the
    # arm settles against gravity and the muscles' stiffness (j1, the lightly damped
    # rotation about the vertical, is left balanced: it would swing for much longer)
    constant = [2.2e5, 2.2e5, 3.2e5, 1.2e5, 1.2e5, 3.2e5]
    still = RubberEffects(hysteresis=False, creep=False)
    a, b = both(3, np.tile(constant, (round(10.0 / PERIOD), 1)), still)
    assert np.max(np.abs(a[-1] - a[-2])) < 1e-5  # at rest (rad per period)
    assert np.all(np.abs(np.degrees(a[-1, 1:])) > 5)  # and bent
    np.testing.assert_allclose(b[-1], a[-1], atol=1e-9)


def ramping_tubes(setpoints):
    """How many (tube, period) pairs of the programme run into the valves' rate limit."""
    p, count = np.full(setpoints.shape[1], MEAN_PRESSURE), 0
    for target in setpoints:
        segment = ValveSegment.plan(p, target, TAU, RATE_LIMIT)
        count += int(np.sum(segment.t_ramp > 0))
        p = segment.at(PERIOD)
    return count


def test_both_models_follow_the_same_transient():
    setpoints = programme(5, round(2.0 / PERIOD))  # sines and steps
    assert ramping_tubes(setpoints) >= 2  # the valves' ramps are part of it
    a, b = both(5, setpoints)
    assert np.max(np.abs(np.degrees(a))) > 2  # the arm moved
    np.testing.assert_allclose(b, a, atol=1e-9)  # rad, every period


def test_the_peer_rejects_an_unknown_integrator():
    with pytest.raises(ValueError, match="integrator must be one of"):
        MujocoArm(exudyn_arm(1, 1e-3, "RK44"), step=1e-3, integrator="RK45")
