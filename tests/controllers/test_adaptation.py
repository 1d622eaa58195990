"""Adapting to a changed plant: the valve-lag model, the change detector, forgetting."""

import io
import math
import time

import numpy as np
import pytest

from handeye_controllers.learning.change import ChangeDetector
from handeye_controllers.learning.frames import FrameError, read_frame, write_forget
from handeye_controllers.learning.learner import InlineLearner, ProcessLearner
from handeye_controllers.learning.memory import FifoMemory, HypercubeBins
from handeye_controllers.learning.network import Network
from handeye_controllers.learning.valve_lag import ValveLag
from handeye_hal.recording import load_log
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario

from ..conftest import SCENARIOS, wait_until


def test_valve_lag_learns_alpha_of_a_first_order_valve_and_inverts_it():
    rng = np.random.default_rng(1)
    alpha = math.exp(-0.02 / 0.04)  # a 40 ms valve at 20 ms
    lag, p = ValveLag(), 0.0
    assert lag.alpha == 0.5  # nothing seen yet
    for _ in range(2000):
        u = float(rng.uniform(-1, 1))
        after = alpha * p + (1 - alpha) * u + 1e-3 * rng.standard_normal()
        lag.update(p, u, after)
        p = after
    assert abs(lag.alpha - alpha) < 0.01
    u = lag.setpoint(now=0.2, wanted=0.5)  # one period later the pressure is the wanted one
    assert abs(alpha * 0.2 + (1 - alpha) * u - 0.5) < 0.01
    assert u > 0.5  # it overshoots the set-point to beat the lag


def test_valve_lag_stays_bounded_and_refuses_bad_parameters():
    lag = ValveLag(largest=0.9)
    for _ in range(100):
        lag.update(0.0, 1.0, 0.0)  # the pressure never follows: α would be 1
    assert lag.alpha == 0.9
    with pytest.raises(ValueError, match="largest"):
        ValveLag(largest=1.0)


def test_change_detector_is_quiet_on_stationary_errors_and_fires_on_a_jump():
    rng = np.random.default_rng(2)
    detector = ChangeDetector(fast=25, slow=1000, ratio=8.0, settle=1500)
    stationary = 0.002 * rng.chisquare(1, size=20000)  # squared errors of a converged fit
    assert not any(detector.update(float(e)) for e in stationary)
    fired = [detector.update(float(e)) for e in 20 * 0.002 * rng.chisquare(1, size=200)]
    assert any(fired) and fired.index(True) < 40  # within a short window of the jump
    assert detector.changes == 1
    # after a change it settles again before it can report another
    assert not any(detector.update(float(e)) for e in 50 * 0.002 * rng.chisquare(1, 1000))


def test_change_detector_waits_for_the_learner_to_settle():
    detector = ChangeDetector(settle=100)
    errors = np.r_[np.full(50, 1.0), np.full(40, 100.0)]  # a jump inside the settling time
    assert not any(detector.update(float(e)) for e in errors)
    settled = ChangeDetector(settle=100)  # the same jump after a long quiet spell is reported
    assert any(settled.update(float(e)) for e in np.r_[np.full(2000, 1.0), np.full(40, 100.0)])
    with pytest.raises(ValueError):
        ChangeDetector(fast=10, slow=10)


@pytest.mark.parametrize("memory", [FifoMemory(1, 1, 100),
                                    HypercubeBins([-1], [1], 20, 1, replace="newer")])
def test_a_learner_that_forgets_keeps_its_weights_until_it_has_new_samples(memory):
    network = Network(1, 4, 1)
    learner = InlineLearner(network, memory, network.initial_weights(np.random.default_rng(0)),
                            refill=10)
    for x in np.linspace(-1, 1, 20):
        learner.add(np.array([x]), np.array([np.sin(x)]))
    learner.update()
    trained = learner.weights().copy()
    learner.forget()
    assert len(learner.memory) == 0
    for x in np.linspace(-1, 1, 9):  # fewer than `refill`: no round on them
        learner.add(np.array([x]), np.array([2.0]))
        learner.update()
        assert np.array_equal(learner.weights(), trained)
    learner.add(np.array([0.1]), np.array([2.0]))  # the tenth, in a bin of its own
    learner.update()
    assert not np.array_equal(learner.weights(), trained)


def test_a_memory_that_never_refills_does_not_stop_learning():
    network = Network(1, 4, 1)
    memory = HypercubeBins([-1], [1], 4, 1, replace="newer")  # never more than 4 samples
    learner = InlineLearner(network, memory, network.initial_weights(np.random.default_rng(0)),
                            refill=10, min_samples=2)
    learner.forget()
    learner.update()
    trained = learner.weights().copy()
    for k in range(99):  # under ten times `refill` offered: still waiting
        learner.add(np.array([np.sin(k)]), np.array([1.0]))
        learner.update()
        assert np.array_equal(learner.weights(), trained)
    learner.add(np.array([0.3]), np.array([1.0]))
    learner.update()
    assert not np.array_equal(learner.weights(), trained)


def test_the_learner_process_forgets_on_a_forget_frame():
    network = Network(1, 4, 1)
    learner = ProcessLearner(network, FifoMemory(1, 1, 100),
                             network.initial_weights(np.random.default_rng(0)), refill=1000)
    try:
        for x in np.linspace(-1, 1, 20):
            learner.add(np.array([x]), np.array([np.sin(x)]))
        assert wait_until(lambda: learner.rounds > 0)
        learner.forget()
        assert len(learner.memory) == 0  # the mirror here
        time.sleep(0.3)  # rounds under way end; then none until 1000 new samples
        rounds = learner.rounds
        learner.add(np.array([0.5]), np.array([1.0]))
        time.sleep(0.5)
        assert learner.rounds == rounds  # the process's memory was emptied too
    finally:
        learner.close()
    assert learner._process.returncode == 0


def test_forget_frames_carry_nothing():
    stream = io.BytesIO()
    write_forget(stream)
    stream.seek(0)
    assert read_frame(stream) == ("F", None)
    with pytest.raises(FrameError):
        read_frame(io.BytesIO(b"\x08\x00\x00\x00F" + bytes(8)))


@pytest.mark.slow
def test_the_payload_change_is_detected_once_and_the_error_recovers(tmp_path):
    scenario = load_scenario(SCENARIOS / "softarm-adaptation.toml", ["duration=200.0"])
    result = run_scenario(scenario, tmp_path / "run", progress=False)
    changes = load_log(tmp_path / "run")["ctrl.changes"]
    t = load_log(tmp_path / "run")["t"]
    detected = t[np.argmax(changes > 0)]
    assert changes[-1] == 1 and 150.8 < detected < 152.0  # the payload changes at 150.8 s
    assert result.metrics["baseline_rms_deg"] < 0.6
    assert result.metrics["recovery_periods"] <= 5
