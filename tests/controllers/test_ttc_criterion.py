"""The criterionator and interpolator of the time-to-contact controller (thesis 5.3-5.5)."""

from __future__ import annotations

import numpy as np

from handeye_controllers.ttc.criterion import VisualInterpolator, approach_order, criterionator


def test_a_trajectory_on_the_stopping_criteria_stays_on_it():
    # constant deceleration (n = 2): d(t) = c (τ − t)², ξ0 = c τ², ξ1 = −2 c τ
    tau, c = 20, np.array([1e-3, -2e-3, 5e-4])
    xi0, xi1 = c * tau**2, -2 * c * tau
    for i in range(tau - 1):
        np.testing.assert_allclose(approach_order(xi0, xi1, tau - i), 2.0)
        xi0, xi1, xi2 = criterionator(xi0, xi1, tau - i)
        np.testing.assert_allclose(xi2, c, rtol=1e-9)  # the constant deceleration
        np.testing.assert_allclose(xi0, c * (tau - i - 1) ** 2, rtol=1e-9)
        np.testing.assert_allclose(xi1, -2 * c * (tau - i - 1), rtol=1e-9)


def test_any_start_is_brought_to_rest_on_time():
    xi0, xi1 = np.array([0.3, -0.2, 0.05]), np.array([0.01, 0.0, -0.001])
    for remaining in range(25, 0, -1):
        xi0, xi1, _ = criterionator(xi0, xi1, remaining)
    np.testing.assert_allclose(xi0, 0.0, atol=1e-12)  # at contact when τ runs out


def test_the_interpolator_recovers_a_quadratic_motion_and_extrapolates_gaps():
    interpolator = VisualInterpolator(window=6)
    motion = [np.array([1.0 + 0.1 * t - 0.01 * t**2, 2.0 - 0.05 * t, 0.5]) for t in range(10)]
    for t in range(10):
        if t != 8:  # a frame without a complete blob
            interpolator.add(t, motion[t])
    xi0, xi1 = interpolator.estimate(9)
    np.testing.assert_allclose(xi0, motion[9], atol=1e-9)
    np.testing.assert_allclose(xi1, [0.1 - 0.02 * 9, -0.05, 0.0], atol=1e-9)


def test_the_order_is_rounded_up_and_at_least_two():
    xi0 = np.array([1.0, 1.0, 1.0, 1.0])
    # on an order-3 approach, slightly past it, at rest and moving away
    xi1 = np.array([-3.0, -3.2, 0.0, 0.5]) / 10
    np.testing.assert_allclose(approach_order(xi0, xi1, 10.0), [3.0, 4.0, 2.0, 2.0])
