"""The local GP models: incremental Cholesky against fresh factors, prediction against a
batch GP, Algorithm 2's routing and founding, and pre-training."""

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from handeye_controllers.gpr.cholesky import append, drop_first, rank_one_update
from handeye_controllers.gpr.fit import pretrain
from handeye_controllers.gpr.local import Hyperparameters, LocalGPR, LocalModel

HYPER = Hyperparameters(signal=1.3, noise=0.05, lengths=np.array([0.7, 1.1, 0.9, 2.0, 1.5]))


def gram(x, h=HYPER):
    return h.kernel(x, x) + h.noise * np.eye(len(x))


def test_appending_rows_gives_the_fresh_factor():
    x = np.random.default_rng(0).normal(size=(60, 5))
    factor = np.zeros((0, 0))
    for i in range(len(x)):
        column = HYPER.kernel(x[:i], x[i:i + 1])[:, 0]
        factor = append(factor, column, HYPER.signal + HYPER.noise)
    np.testing.assert_allclose(factor, np.linalg.cholesky(gram(x)), atol=1e-9)


def test_dropping_the_oldest_gives_the_fresh_factor():
    x = np.random.default_rng(1).normal(size=(80, 5))
    factor = np.linalg.cholesky(gram(x))
    for k in range(1, 30):
        factor = drop_first(factor)
        np.testing.assert_allclose(factor, np.linalg.cholesky(gram(x[k:])), atol=1e-9)


def test_rank_one_update():
    rng = np.random.default_rng(2)
    a = rng.normal(size=(20, 20))
    a = a @ a.T + 20 * np.eye(20)
    v = rng.normal(size=20)
    np.testing.assert_allclose(rank_one_update(np.linalg.cholesky(a), v),
                               np.linalg.cholesky(a + np.outer(v, v)), atol=1e-9)


def test_a_full_model_slides_its_window_and_keeps_its_factor_exact():
    rng = np.random.default_rng(3)
    x, y = rng.normal(size=(70, 5)), rng.normal(size=(70, 2))
    model = LocalModel((HYPER, HYPER), x[:40], y[:40], capacity=50)
    for xi, yi in zip(x[40:], y[40:], strict=True):
        model.add(xi, yi)
    assert model.size == 50
    np.testing.assert_array_equal(model.x, x[-50:])
    np.testing.assert_allclose(model.factors[0], np.linalg.cholesky(gram(x[-50:])), atol=1e-9)
    np.testing.assert_allclose(model.beta[:, 1], np.linalg.solve(gram(x[-50:]), y[-50:, 1]),
                               atol=1e-8)


def test_the_prediction_is_the_batch_gp_mean():
    rng = np.random.default_rng(4)
    x = rng.uniform(-2, 2, size=(40, 5))
    y = np.sin(x[:, 0]) + 0.3 * x[:, 3] + 0.05 * rng.normal(size=40)
    kernel = ConstantKernel(HYPER.signal, "fixed") * RBF(HYPER.lengths, "fixed") + \
        WhiteKernel(HYPER.noise, "fixed")
    batch = GaussianProcessRegressor(kernel, optimizer=None).fit(x, y)
    model = LocalModel((HYPER,), x, y[:, None], capacity=100)
    queries = rng.uniform(-2, 2, size=(10, 5))
    ours = np.array([model.predict(q)[0] for q in queries])
    np.testing.assert_allclose(ours, batch.predict(queries), atol=1e-9)


def blended(threshold=0.2):
    lgpr = LocalGPR((HYPER, HYPER, HYPER), widths=np.ones(3), capacity=30,
                    threshold=threshold, input_scale=np.ones(5), output_scale=np.ones(3))
    rng = np.random.default_rng(5)
    for centre in ([0.0, 0.0, 0.0], [3.0, 0.0, 0.0]):
        a = np.array(centre) + 0.2 * rng.normal(size=(20, 3))
        x = np.c_[a, rng.normal(size=(20, 2))]
        lgpr.add_model(x, 0.1 * x[:, :3])
    return lgpr


def test_samples_go_to_the_most_similar_model_or_found_one():
    lgpr = blended()
    assert lgpr.update(np.array([2.9, 0.1, 0.0, 0.0, 0.0]), np.zeros(3)) == 1
    assert lgpr.models[1].size == 21
    far = lgpr.update(np.array([0.0, 6.0, 0.0, 1.0, 1.0]), np.ones(3))
    assert far == 2 and len(lgpr.models) == 3 and lgpr.models[2].size == 1
    np.testing.assert_allclose(lgpr.centres[2], [0.0, 6.0, 0.0])


def test_the_blend_weighs_models_by_similarity():
    lgpr = blended()
    x = np.array([1.5, 0.0, 0.0, 0.3, -0.2])  # half-way: both models count equally
    w = lgpr.similarities(x[:3])
    expected = (w[0] * lgpr.models[0].predict(x) + w[1] * lgpr.models[1].predict(x)) / w.sum()
    np.testing.assert_allclose(lgpr.predict(x), expected)


@pytest.mark.parametrize("clusters", [3, 6])
def test_pretraining_learns_a_known_inverse_map(clusters):
    """Δa = M·Δz with a smooth actuation-dependent gain: learned well enough to invert."""
    rng = np.random.default_rng(6)
    a = rng.uniform(0, 3e5, size=(600, 3))
    dz = rng.uniform(-30, 30, size=(600, 2))
    gain = 1e3 * (1 + a[:, :1] / 3e5)
    da = np.c_[gain[:, 0] * dz[:, 0], gain[:, 0] * dz[:, 1], -gain[:, 0] * dz.sum(axis=1)]
    lgpr = pretrain(np.c_[a, dz], da, np.random.default_rng(0), n_actuators=3,
                    clusters=clusters, capacity=300, threshold=0.1, fit_points=200)
    assert len(lgpr.models) == clusters
    assert all(m.size <= 300 for m in lgpr.models)
    test = np.array([1.5e5, 1.0e5, 0.5e5, 10.0, -5.0])
    truth = 1e3 * 1.5 * np.array([10.0, -5.0, -5.0])
    np.testing.assert_allclose(lgpr.predict(test), truth, rtol=0.05, atol=300)
