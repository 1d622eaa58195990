"""The Singer manoeuvring-target filter (seed 002, eqs. 1-3) and its baselines."""

import math

import numpy as np
import pytest

from handeye_controllers.tracking.singer import (
    ConstantVelocityTracker,
    RawTracker,
    SingerTracker,
    singer_noise,
    singer_transition,
)


def test_transition_matches_eq_2_and_its_limits():
    T, beta = 0.08, 0.7
    e = math.exp(-beta * T)
    expected = np.array([[1, T, (beta * T - 1 + e) / beta**2], [0, 1, (1 - e) / beta],
                         [0, 0, e]])
    np.testing.assert_allclose(singer_transition(T, beta), expected, rtol=1e-12)
    # β → 0: constant acceleration; β → ∞: the acceleration is forgotten at once
    np.testing.assert_allclose(singer_transition(T, 1e-7),
                               [[1, T, T * T / 2], [0, 1, T], [0, 0, 1]], atol=1e-8)
    np.testing.assert_allclose(singer_transition(T, 1e7), [[1, T, 0], [0, 1, 0], [0, 0, 0]],
                               atol=1e-6)
    with pytest.raises(ValueError):
        singer_transition(-1.0, 1.0)


def test_process_noise_of_the_acceleration_is_exact():
    T, beta, sigma = 0.08, 0.5, 1.3
    q = singer_noise(T, beta, sigma)
    assert q[2, 2] == pytest.approx(sigma**2 * (1 - math.exp(-2 * beta * T)), rel=1e-10)
    assert np.all(np.linalg.eigvalsh(q) > 0)


def simulate(steps, T, beta, sigma_m, sigma_w, seed):
    rng = np.random.default_rng(seed)
    F, Q = singer_transition(T, beta), singer_noise(T, beta, sigma_m)
    root = np.linalg.cholesky(Q)
    x = np.zeros((2, 3))
    truth, measured = [], []
    for _ in range(steps):
        x = x @ F.T + rng.standard_normal((2, 3)) @ root.T
        truth.append(x[:, 0].copy())
        measured.append(x[:, 0] + sigma_w * rng.standard_normal(2))
    return np.array(truth), np.array(measured)


def test_filter_is_consistent_on_simulated_manoeuvres():
    T, beta, sigma_m, sigma_w = 0.08, 0.5, 2.0, 0.005
    truth, measured = simulate(3000, T, beta, sigma_m, sigma_w, seed=1)
    tracker = SingerTracker(T, sigma_m, beta, sigma_w)
    nees = []
    for k, (x, z) in enumerate(zip(truth, measured, strict=True)):
        tracker.update(z)
        if k > 50:
            nees.append(tracker.nees(x))
    assert 1.7 < np.mean(nees) < 2.3  # two axes: the expected value is 2


def test_singer_beats_the_baselines_on_a_manoeuvring_target():
    T, beta, sigma_m, sigma_w = 0.08, 1.0, 0.7, 0.005  # a model train's scale
    rt = 3 * T  # a reaction time of three frames
    truth, measured = simulate(600, T, beta, sigma_m, sigma_w, seed=2)
    trackers = {"singer": SingerTracker(T, sigma_m, beta, sigma_w),
                "cv": ConstantVelocityTracker(T, sigma_a=sigma_m, measurement_noise=sigma_w),
                "raw": RawTracker()}
    ahead = round(rt / T)
    errors = {name: [] for name in trackers}
    for k in range(len(truth) - ahead):
        for name, tracker in trackers.items():
            tracker.update(measured[k])
            if k > 50:
                errors[name].append(np.linalg.norm(tracker.predict(rt) - truth[k + ahead]))
    rms = {name: math.sqrt(np.mean(np.square(e))) for name, e in errors.items()}
    assert rms["singer"] < 0.9 * rms["cv"] and rms["cv"] < rms["raw"]


def test_a_lost_target_is_predicted_on_and_reacquired():
    T = 0.08
    tracker = SingerTracker(T, sigma_m=1.0, beta=0.5, measurement_noise=0.005)
    for k in range(50):  # constant velocity 0.5 m/s along x
        tracker.update(np.array([0.5 * k * T, 0.0]))
    for _ in range(5):  # five frames without the target
        tracker.update(None)
    assert tracker.estimate[0] == pytest.approx(0.5 * 54 * T, abs=0.01)
    tracker.update(np.array([0.5 * 55 * T, 0.0]))
    assert tracker.estimate[0] == pytest.approx(0.5 * 55 * T, abs=0.005)
