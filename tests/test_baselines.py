"""Nearest-neighbour baselines pick the right training index."""

import numpy as np
import pytest
import torch

from spec2shape.evaluation.baselines import (
    nearest_neighbor_indices,
    nearest_neighbor_latent,
    nearest_neighbor_spectrum,
)


def test_nn_spectrum_picks_perturbed_source():
    rng = np.random.default_rng(0)
    train = np.sort(rng.uniform(0.1, 40.0, size=(200, 30)), axis=1)
    pick = rng.integers(0, 200, size=25)
    query = train[pick] + rng.normal(scale=1e-3, size=(25, 30))
    idx = nearest_neighbor_spectrum(train, query)
    assert idx.dtype == torch.int64
    np.testing.assert_array_equal(idx.numpy(), pick)


def test_nn_matches_brute_force_and_tie_goes_to_lowest_index():
    rng = np.random.default_rng(1)
    train = rng.normal(size=(50, 4))
    query = rng.normal(size=(17, 4))
    brute = np.argmin(((query[:, None, :] - train[None]) ** 2).sum(-1), axis=1)
    np.testing.assert_array_equal(nearest_neighbor_latent(train, query).numpy(), brute)
    # Points equidistant from rows 1 and 2 (1-D: 0 and 2 around query 1).
    ref = torch.tensor([[10.0], [0.0], [2.0]])
    assert nearest_neighbor_indices(ref, torch.tensor([[1.0]])).item() == 1


def test_nn_resolves_close_points_exactly():
    # Two candidates 1e-7 apart far from the origin: the ‖a‖²+‖b‖²−2ab shortcut in float32
    # could not separate them; the exact search must.
    ref = torch.tensor([[1e4, 1e4], [1e4 + 2e-7, 1e4]], dtype=torch.float64)
    q = torch.tensor([[1e4 + 1.5e-7, 1e4]], dtype=torch.float64)
    assert nearest_neighbor_indices(ref, q).item() == 1


def test_nn_rejects_bad_input():
    with pytest.raises(ValueError, match="30 columns but queries have 15"):
        nearest_neighbor_spectrum(np.ones((3, 30)), np.ones((2, 15)))
    with pytest.raises(ValueError, match="empty"):
        nearest_neighbor_latent(np.ones((0, 4)), np.ones((2, 4)))
    with pytest.raises(ValueError, match=r"rows \[1\]"):
        nearest_neighbor_spectrum(np.array([[1.0, 2.0], [np.nan, 1.0]]), np.ones((1, 2)))


# -- ridge regression λ → X -------------------------------------------------------------------
from spec2shape.evaluation.baselines import fit_ridge, select_ridge  # noqa: E402


def test_ridge_fit_by_hand():
    # λ = 1, 2, 3 → a = (λ − 2) / √(2/3) = (−√1.5, 0, √1.5); y = 1, 3, 2 → ȳ = 2, y − ȳ =
    # (−1, 1, 0); Σ a y = √1.5, Σ a² = 3, so W = √1.5 / (3 + w). At λ = 4, a = 2√1.5 and
    # ŷ = 2 + 2 · 1.5 / (3 + w): 3 for w = 0 (least squares), 2.75 for w = 1.
    lam = np.array([[1.0], [2.0], [3.0]])
    y = np.array([1.0, 3.0, 2.0]).reshape(3, 1, 1)
    for w, expected in ((0.0, 3.0), (1.0, 2.75), (3.0, 2.5)):
        pred = fit_ridge(lam, y, w).predict(np.array([[4.0]]))
        assert pred.shape == (1, 1, 1)
        assert float(pred[0, 0, 0]) == pytest.approx(expected, rel=1e-12)


def test_ridge_matches_normal_equations():
    rng = np.random.default_rng(0)
    lam = rng.uniform(1, 50, (40, 5))
    x = rng.normal(size=(40, 7, 3))
    w = 2.5
    a = (lam - lam.mean(0)) / lam.std(0)
    y = (x - x.mean(0)).reshape(40, -1)
    coef = np.linalg.solve(a.T @ a + w * np.eye(5), a.T @ y)  # (AᵀA + wI)⁻¹ AᵀY
    q = rng.uniform(1, 50, (3, 5))
    expected = x.mean(0) + (((q - lam.mean(0)) / lam.std(0)) @ coef).reshape(3, 7, 3)
    assert np.allclose(fit_ridge(lam, x, w).predict(q), expected, atol=1e-10)


def test_ridge_validation_picks_the_right_weight():
    rng = np.random.default_rng(1)
    lam = rng.uniform(1, 10, (30, 3))
    truth = rng.normal(size=(3, 4 * 3))
    x = (lam @ truth).reshape(30, 4, 3)
    val_lam = rng.uniform(1, 10, (10, 3))
    # Noise-free linear data: the smallest weight wins on a validation set of the same map.
    exact = select_ridge(lam, x, val_lam, (val_lam @ truth).reshape(10, 4, 3))
    assert exact.weight == pytest.approx(30 * 1e-8)
    assert np.allclose(exact.predict(val_lam), (val_lam @ truth).reshape(10, 4, 3), atol=1e-5)
    # Validation shapes all equal to the training mean: the strongest shrinkage wins.
    flat = np.broadcast_to(x.mean(0), (10, 4, 3))
    shrunk = select_ridge(lam, x, val_lam, flat, weights=(1e-3, 1.0, 100.0))
    assert shrunk.weight == pytest.approx(30 * 100.0)
    assert list(shrunk.val_errors) == [1e-3, 1.0, 100.0]
    assert shrunk.val_errors[100.0] < shrunk.val_errors[1.0] < shrunk.val_errors[1e-3]
    # An intermediate optimum: noisy training targets, validation on the noise-free map;
    # the chosen weight is the grid's argmin of the recomputed validation errors.
    noisy = x + rng.normal(scale=30.0, size=x.shape)
    grid = (1e-4, 1e-2, 1.0, 100.0)
    chosen = select_ridge(lam, noisy, val_lam, (val_lam @ truth).reshape(10, 4, 3), grid)
    by_hand = {
        g: float(
            ((fit_ridge(lam, noisy, 30 * g).predict(val_lam) - (val_lam @ truth).reshape(10, 4, 3))
              ** 2).sum(-1).mean(-1).mean()
        )
        for g in grid
    }  # fmt: skip
    assert chosen.weight == pytest.approx(30 * min(grid, key=by_hand.get))
    assert chosen.val_errors == pytest.approx(by_hand)
