"""Isospectralization (Cosmo et al. 2019) on the differentiable sparse spectrum."""

import math

import numpy as np
import pytest
import torch
import trimesh

from spec2shape.baselines import IsospectralizationConfig, isospectralize
from spec2shape.baselines.isospectralization import MeshOperators, cosine_decay
from spec2shape.spectral.autograd import fem_eigenvalues, fem_pencil


@pytest.fixture(scope="module")
def ellipsoid():
    """A jittered ellipsoid of face size (0.1 m semi-axis), 162 vertices, and its spectrum."""
    rng = np.random.default_rng(0)
    s = trimesh.creation.icosphere(2)
    v = 0.1 * (s.vertices * [1.0, 0.8, 0.6] + 0.01 * rng.standard_normal(s.vertices.shape))
    f = np.asarray(s.faces)
    mu = fem_eigenvalues(torch.tensor(v), f, 20, order=1, mass="lumped").numpy()
    return v, f, mu


def test_cosine_decay_endpoints():
    assert cosine_decay(0, 100, 0.01) == pytest.approx(1.0)
    assert cosine_decay(25, 100, 0.01) == pytest.approx(0.01 + 0.99 * 0.5)
    assert cosine_decay(50, 100, 0.01) == pytest.approx(0.01)
    assert cosine_decay(99, 100, 0.01) == pytest.approx(0.01)


def test_regulariser_operators_match_independent_formulas(ellipsoid):
    v, f, _ = ellipsoid
    ops = MeshOperators(f, len(v))
    x = torch.tensor(v)
    u = torch.tensor(np.random.default_rng(2).standard_normal(v.shape))
    K, M = fem_pencil(v, f, order=1, mass="lumped")  # cotangent stiffness, vertex areas
    np.testing.assert_allclose(ops.cotan_apply(x, u).numpy(), K @ u.numpy(), atol=1e-12)
    np.testing.assert_allclose(ops.vertex_areas(x).numpy()[:, 0], M.diagonal(), rtol=1e-12)
    mesh = trimesh.Trimesh(v, f, process=False)
    assert float(ops.volume(x)) == pytest.approx(mesh.volume, rel=1e-10)
    adj = np.zeros((len(v), len(v)))
    for a, b in ((0, 1), (1, 2), (2, 0)):
        adj[f[:, a], f[:, b]] = adj[f[:, b], f[:, a]] = 1
    umb = adj @ u.numpy() / adj.sum(1, keepdims=True) - u.numpy()
    np.testing.assert_allclose(ops.umbrella(u).numpy(), umb, atol=1e-12)


def test_recovers_a_shape_from_its_own_spectrum(ellipsoid):
    v, f, mu = ellipsoid
    start = 1.05 * v  # scaled copy: every eigenvalue off by 1/1.05²
    cfg = IsospectralizationConfig(evals=(20,), steps=150, lr=1e-4)
    out = isospectralize(start, f, mu, cfg)
    err0 = ((start - v) ** 2).sum(1).mean()
    err = ((out.vertices - v) ** 2).sum(1).mean()
    assert err < 0.5 * err0
    assert out.history[-1]["spectral"] < 1e-3 * out.history[0]["spectral"]
    assert out.vertices.shape == v.shape and out.restarts == 0


def test_loss_decreases_monotonically_over_a_stage(ellipsoid):
    v, f, mu = ellipsoid
    cfg = IsospectralizationConfig(evals=(10,), steps=10)  # the authors' lr, clip, weights
    runs = [isospectralize(1.05 * v, f, mu, cfg).history for _ in range(2)]
    total = np.array([h["total"] for h in runs[0]])
    assert len(total) == 10 and np.all(np.diff(total) < 0)
    assert total == pytest.approx([h["total"] for h in runs[1]], rel=1e-12)  # deterministic


def test_units_and_stages(ellipsoid):
    v, f, mu = ellipsoid
    cfg = IsospectralizationConfig(evals=(5, 10), steps=3, length_unit_m=0.01, min_eval_loss=None)
    out = isospectralize(100 * v, f, mu / 1e4, cfg)  # the same shape in cm
    ref = isospectralize(v, f, mu, IsospectralizationConfig(evals=(5, 10), steps=3))
    # The loss is evaluated in metres whatever the input unit ...
    for key in ("spectral", "curvature", "smoothness", "volume", "l2"):
        assert out.history[0][key] == pytest.approx(ref.history[0][key], rel=1e-9, abs=1e-12)
    # ... and each of the 6 Adam steps moves a coordinate by at most ~lr metres (Adam turns
    # round-off-sized gradients into full steps, so the two runs need not agree exactly).
    assert np.abs(out.vertices / 100 - v).max() <= 6 * 1.01 * cfg.lr
    assert [h["stage"] for h in out.history] == [5] * 3 + [10] * 3
    assert math.isfinite(out.seconds)


def test_bad_input(ellipsoid):
    v, f, mu = ellipsoid
    with pytest.raises(ValueError, match="target_evals needs 30"):
        isospectralize(v, f, mu[:20])
    with pytest.raises(ValueError, match="mass"):
        IsospectralizationConfig(mass="diagonal")
