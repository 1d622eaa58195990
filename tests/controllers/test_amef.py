"""AMEF network sizing: the fit recovers known models, the minimal-resources point is the
Lagrange optimum, the grid learns, and `handeye size-network` runs end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

from handeye_controllers.learning.amef import (
    AmefModel,
    choose_orders,
    fit_amef,
    minimal_resources,
    size_grid,
)
from handeye_hal.cli import main

HIDDEN = np.array([2.0, 4, 6, 8, 12, 16, 24, 32])
SAMPLES = np.array([50.0, 100, 200, 400, 800, 1600])


def _grid() -> tuple[np.ndarray, np.ndarray]:
    k, n = np.meshgrid(HIDDEN, SAMPLES, indexing="ij")
    return k.ravel(), n.ravel()


@pytest.mark.parametrize("form", ["power", "sqrt"])
def test_the_fit_recovers_known_coefficients(form):
    truth = AmefModel(1, 3, form, ((0, 1), (1, 0), (0, 2), (1, 1), (2, 0), (0, 3), (1, 2),
                                   (2, 1), (3, 0)),
                      np.array([0.8, 2.0, 1.5, 30.0, -40.0, 0.5, 60.0, 10.0, 900.0]))
    k, n = _grid()
    model = fit_amef(k, n, truth(k, n), pmin=1, pmax=3, form=form)
    assert model.terms == truth.terms
    np.testing.assert_allclose(model.coefficients, truth.coefficients, rtol=1e-6, atol=1e-6)


def test_orders_are_chosen_by_how_well_the_fit_predicts_left_out_points():
    truth = AmefModel(1, 2, "power", ((0, 1), (1, 0), (0, 2), (1, 1), (2, 0)),
                      np.array([1.0, 20.0, 2.0, 50.0, 300.0]))
    k, n = _grid()
    rng = np.random.default_rng(3)
    noisy = truth(k, n) * (1 + 0.01 * rng.standard_normal(k.shape))
    model, scores = choose_orders(k, n, noisy, orders=range(1, 5))
    assert (model.pmin, model.pmax) == (1, 2)
    assert scores[(1, 2)] < scores[(1, 1)] / 5  # a model too simple predicts badly
    assert scores[(1, 2)] < scores[(2, 2)]      # one without the 1/κ, 1/N terms too
    # and it predicts the error of a network it never saw
    assert float(model(10.0, 300.0)) == pytest.approx(float(truth(10.0, 300.0)), rel=0.02)


def test_the_minimal_resources_point_is_the_lagrange_optimum():
    # ε = a/N + b/κ: least κ·N on ε = ε0 where a/N = b/κ = ε0/2
    a, b, eps = 50.0, 3.0, 0.2
    model = AmefModel(1, 1, "power", ((0, 1), (1, 0)), np.array([b, a]))
    hidden, samples = minimal_resources(model, eps)
    assert hidden == pytest.approx(2 * b / eps, rel=1e-4)
    assert samples == pytest.approx(2 * a / eps, rel=1e-4)
    assert minimal_resources(model, 1e-4, hidden_range=(1.0, 10.0)) is None  # beyond reach


def test_the_grid_learns_a_smooth_map_better_with_more_samples():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (700, 2))
    y = np.c_[np.sin(2 * x[:, 0]) * x[:, 1], np.cos(x[:, 0] + x[:, 1])]
    calls = []
    grid = size_grid(x, y, np.random.default_rng(1), hidden=(3, 8), samples=(20, 300),
                     repeats=2, validation=300, evaluations=200,
                     progress=lambda: calls.append(1))
    assert grid.generalisation.shape == (2, 2) and len(calls) == 8
    assert np.all(grid.generalisation[:, 1] < grid.generalisation[:, 0])  # more samples
    assert np.all(grid.learning <= grid.generalisation + 1e-9)             # fit ≤ test
    assert grid.generalisation[1, 1] < 0.1


def test_size_network_from_the_cli(tmp_path, capsys):
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (400, 2))
    np.savez(tmp_path / "samples.npz", x=x, y=np.sin(2 * x[:, :1]) + x[:, 1:] ** 2)
    out = tmp_path / "sizing"
    code = main(["size-network", str(tmp_path / "samples.npz"), "--accuracy", "0.1",
                 "--hidden", "2,4,8", "--sizes", "20,50,100,200", "--repeats", "2",
                 "--validation", "150", "--evaluations", "150", "--out", str(out)])
    assert code == 0
    summary = json.loads((out / "sizing.json").read_text())
    assert set(summary["fits"]) == {"power", "sqrt"}
    assert summary["grid"]["hidden"] == [2.0, 4.0, 8.0]
    for fit in summary["fits"].values():
        assert fit["leave_one_out_rms"] >= 0 and fit["pmin"] <= fit["pmax"]
    assert (out / "errors.png").stat().st_size > 0
    assert (out / "minimal-resources.png").stat().st_size > 0
    assert "answer" in capsys.readouterr().out


def test_size_network_on_a_dask_cluster_gives_the_same_grid(tmp_path, capsys):
    pytest.importorskip("distributed")
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (300, 2))
    np.savez(tmp_path / "samples.npz", x=x, y=np.sin(2 * x[:, :1]) + x[:, 1:] ** 2)
    grids = []
    for extra, out in (([], "here"), (["--dask", "--workers", "2"], "dask")):
        code = main(["size-network", str(tmp_path / "samples.npz"), "--accuracy", "0.1",
                     "--hidden", "2,3,4", "--sizes", "20,40,80", "--repeats", "2",
                     "--validation", "100", "--evaluations", "60",
                     "--out", str(tmp_path / out), *extra])
        assert code == 0
        grids.append(json.loads((tmp_path / out / "sizing.json").read_text())["grid"])
    assert grids[0] == grids[1]  # each training's samples and start are drawn up front
    assert main(["size-network", str(tmp_path / "samples.npz"), "--accuracy", "0.1",
                 "--workers", "2"]) == 2
    assert "--scheduler and --workers go with --dask" in capsys.readouterr().err


@pytest.mark.parametrize("content, message", [
    ({"x": np.zeros((10, 2))}, "has no ['y']"),
    ({"x": np.zeros((10, 2)), "y": np.zeros((9, 1))}, "10 inputs but 9 outputs"),
    ({"x": np.full((10, 2), np.nan), "y": np.zeros((10, 1))}, "not finite"),
])
def test_bad_samples_are_refused_clearly(tmp_path, capsys, content, message):
    np.savez(tmp_path / "bad.npz", **content)
    code = main(["size-network", str(tmp_path / "bad.npz"), "--accuracy", "1",
                 "--out", str(tmp_path / "out")])
    assert code != 0
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("options, message", [
    (["--hidden", "20", "--sizes", "20,50,100,200"], "at least 3 of each"),
    (["--accuracy", "nan"], "positive, finite"),
    (["--error-scale", "-1"], "positive, finite factor"),
])
def test_grids_and_scales_that_cannot_answer_are_refused(tmp_path, capsys, options, message):
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (300, 2))
    np.savez(tmp_path / "samples.npz", x=x, y=x[:, :1] ** 2)
    code = main(["size-network", str(tmp_path / "samples.npz"), "--accuracy", "1",
                 "--validation", "50", "--repeats", "1", "--out", str(tmp_path / "o"),
                 *options])
    assert code != 0
    assert message in capsys.readouterr().err


def test_a_missing_sample_file_is_refused_clearly(tmp_path, capsys):
    code = main(["size-network", str(tmp_path / "nothing.npz"), "--accuracy", "1"])
    assert code != 0
    assert "expected a learned-state directory" in capsys.readouterr().err


def test_samples_load_from_a_single_learner_state(tmp_path):
    # a time-to-contact learned state stores its one memory as plain x and y
    from handeye_controllers.learning.sizing import load_samples
    from handeye_controllers.learning.storage import save_arrays

    x, y = np.arange(12.0).reshape(4, 3), np.arange(8.0).reshape(4, 2)
    save_arrays(tmp_path, {"controller": "time-to-contact"},
                {"weights": np.zeros(3), "x": x, "y": y})
    loaded_x, loaded_y = load_samples(tmp_path)
    np.testing.assert_array_equal(loaded_x, x)
    np.testing.assert_array_equal(loaded_y, y)
