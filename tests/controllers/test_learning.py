"""The learning core: networks, minimisers, sample memories, derivatives, learners."""

import threading

import numpy as np
import pytest
from scipy.optimize import check_grad

from handeye_controllers.learning import (
    METHODS,
    BackgroundLearner,
    FifoMemory,
    HypercubeBins,
    InlineLearner,
    Network,
    PolynomialDerivatives,
    minimize,
)
from handeye_controllers.learning.derivatives import fit_derivatives


@pytest.mark.parametrize("activation", ["sigmoid", "tanh"])
def test_gradient_matches_finite_differences(activation):
    rng = np.random.default_rng(3)
    net = Network(3, 4, 2, activation=activation)
    x, y = rng.normal(size=(20, 3)), rng.normal(size=(20, 2))
    w = net.initial_weights(rng, scale=2.0)
    error = check_grad(lambda v: net.error_and_gradient(v, x, y)[0],
                       lambda v: net.error_and_gradient(v, x, y)[1], w)
    assert error < 1e-5 * np.linalg.norm(net.error_and_gradient(w, x, y)[1])
    assert net.error_and_gradient(w, x, y)[0] == pytest.approx(net.error(w, x, y))


@pytest.mark.parametrize("method", METHODS)
def test_each_minimiser_solves_a_quadratic_bowl(method):
    rng = np.random.default_rng(0)
    m = rng.normal(size=(6, 6))
    a = m @ m.T + 6 * np.eye(6)  # well-conditioned, positive definite
    b = rng.normal(size=6)
    solution = np.linalg.solve(a, b)

    def fun(w):
        return 0.5 * w @ a @ w - b @ w, a @ w - b

    minimum = fun(solution)[0]
    result = minimize(fun, np.zeros(6), method, target=minimum + 1e-10,
                      max_evaluations=20000, learning_rate=0.02, momentum=0.5)
    assert result.reached_target
    np.testing.assert_allclose(result.weights, solution, atol=1e-4)


def test_conjugate_gradient_fits_xor_from_most_starts():
    net = Network(2, 2, 1)
    x = np.array([[0, 0], [0, 1], [1, 0], [1, 1]], dtype=float)
    y = np.array([[0], [1], [1], [0]], dtype=float)
    wins = sum(minimize(lambda w: net.error_and_gradient(w, x, y),
                        net.initial_weights(np.random.default_rng(s), 2.0), "cg",
                        target=0.1, max_evaluations=1000).reached_target for s in range(20))
    assert wins >= 12


def test_minimiser_stops_at_target_and_budget():
    calls = {"n": 0}

    def fun(w):
        calls["n"] += 1
        return float(w @ w), 2 * w

    result = minimize(fun, np.ones(3), "sd", target=1e-6, max_evaluations=50)
    assert result.reached_target and result.error <= 1e-6
    assert result.evaluations == calls["n"] <= 50
    capped = minimize(fun, np.ones(3), "bp", target=0.0, max_evaluations=7, learning_rate=1e-4)
    assert capped.evaluations == 7 and not capped.reached_target


def test_hypercube_keeps_one_sample_per_bin_and_replaces_as_told():
    better = HypercubeBins([0, 0], [1, 1], granularity=[2, 4], n_outputs=1, replace="better")
    assert better.add([0.1, 0.1], [1.0], quality=1.0)
    assert better.add([0.2, 0.2], [2.0], quality=0.0)  # same bin, better: replaces
    assert not better.add([0.2, 0.1], [3.0], quality=0.5)  # worse: refused
    assert better.add([0.9, 0.9], [4.0])
    assert better.add([5.0, -3.0], [5.0])  # outside the range: an edge bin
    _, y = better.arrays()
    assert len(better) == 3 and sorted(y.ravel()) == [2.0, 4.0, 5.0]
    assert better.cell([0.74, 0.74]) == (1, 2)
    newer = HypercubeBins([0], [1], granularity=3, n_outputs=1, replace="newer")
    newer.add([0.5], [1.0], quality=0.0)
    newer.add([0.5], [2.0], quality=9.0)
    assert newer.arrays()[1].ravel().tolist() == [2.0]


def test_fifo_keeps_the_newest():
    memory = FifoMemory(1, 1, capacity=3)
    for i in range(5):
        memory.add([i], [i])
    assert memory.arrays()[0].ravel().tolist() == [2.0, 3.0, 4.0]
    with pytest.raises(ValueError, match="expected"):
        memory.add([1, 2], [0])


def test_derivatives_of_polynomials_are_exact():
    t = np.linspace(1.0, 1.3, 15)
    for degree in (2, 3):
        y = 0.5 - 2 * t + 3 * t**2 + (0.7 * t**3 if degree == 3 else 0)
        e = fit_derivatives(t, y, at=1.3, max_degree=3)
        assert e.value == pytest.approx(y[-1], abs=1e-9)
        assert e.rate == pytest.approx(-2 + 6 * 1.3 + (2.1 * 1.3**2 if degree == 3 else 0),
                                       abs=1e-7)
        assert e.acceleration == pytest.approx(6 + (4.2 * 1.3 if degree == 3 else 0), abs=1e-5)


def test_derivatives_under_noise_are_accurate_and_their_variance_is_calibrated():
    rng = np.random.default_rng(5)
    sine = PolynomialDerivatives(window=15, degree=2)
    errors = []
    for i in range(400):
        t = i * 0.02
        estimate = sine.update(t, np.sin(t) + 1e-4 * rng.standard_normal())
        if i > 20:
            errors.append(estimate.rate - np.cos(t))
    assert np.sqrt(np.mean(np.square(errors))) < 0.01  # rad/s, bias included
    # On a true quadratic the only error is the noise, which the variance must describe.
    quadratic = PolynomialDerivatives(window=15, degree=2)
    z = []
    for i in range(2000):
        t = i * 0.02
        estimate = quadratic.update(t, 0.3 * t * t - t + 1e-3 * rng.standard_normal())
        if i > 20:
            z.append((estimate.rate - (0.6 * t - 1)) / np.sqrt(estimate.variance[1]))
    assert 0.8 < np.std(z) < 1.25


def test_inline_learner_trains_deterministically():
    net = Network(1, 4, 1)
    x = np.linspace(-1, 1, 30)[:, None]

    def run():
        memory = FifoMemory(1, 1, capacity=100)
        learner = InlineLearner(net, memory, net.initial_weights(np.random.default_rng(1)),
                                evaluations_per_round=30)
        for xi in x:
            learner.add(xi, np.sin(2 * xi))
        for _ in range(5):
            learner.update()
            w = learner.weights()
            learner.add(x[0], np.sin(2 * x[0]))  # a new sample: the next call trains again
        return w, learner.last_error

    (w1, e1), (w2, e2) = run(), run()
    np.testing.assert_array_equal(w1, w2)
    assert e1 == e2 < 0.05


def test_background_learner_never_blocks_the_caller():
    net = Network(1, 3, 1)
    memory = FifoMemory(1, 1, capacity=10)
    for i in range(10):
        memory.add([i / 10], [i / 10])
    entered, release = threading.Event(), threading.Event()
    original = net.error_and_gradient

    class SlowNetwork(Network):
        def error_and_gradient(self, w, x, y):
            entered.set()
            release.wait(timeout=30)  # a learner stuck in a very slow evaluation
            return original(w, x, y)

    slow = SlowNetwork(1, 3, 1)
    start = slow.initial_weights(np.random.default_rng(0))
    learner = BackgroundLearner(slow, memory, start, evaluations_per_round=3)
    try:
        assert entered.wait(timeout=10)  # training is under way and blocked
        got: list[np.ndarray] = []
        caller = threading.Thread(target=lambda: got.append(learner.weights()))
        caller.start()
        caller.join(timeout=5)
        assert not caller.is_alive() and np.array_equal(got[0], start)
    finally:
        release.set()
        learner.close()
