"""Differentiable FEM eigenvalues: finite-difference gradients, clusters, errors."""

import numpy as np
import pytest
import torch
import trimesh

from spec2shape.spectral import mesh_spectrum
from spec2shape.spectral.autograd import fem_eigenvalues, fem_pencil


def bumpy_patch(n=5, seed=0):
    """Open, non-symmetric height-field patch on an n × n grid (simple eigenvalues)."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    z = 0.2 * np.sin(3 * x) * np.cos(2 * y)
    v = np.stack([x.ravel(), y.ravel(), z.ravel()], 1) + 0.03 * rng.standard_normal((n * n, 3))
    a = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
    f = np.concatenate([np.stack([a, a + 1, a + n + 1], 1), np.stack([a, a + n + 1, a + n], 1)])
    return v, f


@pytest.mark.parametrize(
    ("order", "mass"), [(1, "consistent"), (1, "lumped"), (2, "consistent"), (3, "consistent")]
)
def test_gradcheck_against_finite_differences(order, mass):
    v, f = bumpy_patch()
    x = torch.tensor(v, requires_grad=True)
    assert torch.autograd.gradcheck(
        lambda x: fem_eigenvalues(x, f, 6, order=order, mass=mass),
        (x,),
        eps=1e-6,
        atol=1e-6,
        rtol=1e-4,
    )


def test_forward_matches_mesh_spectrum_and_dtype():
    v, f = bumpy_patch(6)
    x = torch.tensor(v, dtype=torch.float32)
    lam = fem_eigenvalues(x, f, 8, order=3)
    assert lam.dtype == torch.float32
    np.testing.assert_allclose(lam.numpy(), mesh_spectrum(v.astype(np.float32), f, k=8), rtol=1e-5)


def test_lumped_mass_is_barycentric_area():
    v, f = bumpy_patch()
    _, M = fem_pencil(v, f, order=1, mass="lumped")
    tri = trimesh.Trimesh(v, f, process=False)
    areas = np.zeros(len(v))
    np.add.at(areas, f.ravel(), np.repeat(tri.area_faces / 3, 3))
    np.testing.assert_allclose(M.diagonal(), areas, rtol=1e-12)
    assert M.nnz == len(v)


def test_repeated_eigenvalues_get_the_cluster_mean_gradient():
    # A regular icosahedron refined once: λ1 = λ2 = λ3 (the l = 1 harmonics), exactly.
    s = trimesh.creation.icosphere(1)
    v, f = np.asarray(s.vertices), np.asarray(s.faces)
    x = torch.tensor(v, requires_grad=True)
    lam = fem_eigenvalues(x, f, 4)
    l = lam.detach().numpy()
    assert l[2] - l[0] < 1e-9 * l[0] < l[3] - l[2]
    (g_sum,) = torch.autograd.grad(lam[:3].sum(), x)
    (g_one,) = torch.autograd.grad(fem_eigenvalues(x, f, 4)[0], x)
    np.testing.assert_allclose(g_one.numpy(), g_sum.numpy() / 3, atol=1e-12)
    # The cluster's sum is smooth: central differences along a random direction.
    d = np.random.default_rng(1).standard_normal(v.shape)
    h = 1e-6
    sums = [mesh_spectrum(v + s * h * d, f, k=3, order=1).sum() for s in (1, -1)]
    np.testing.assert_allclose((sums[0] - sums[1]) / (2 * h), (g_sum.numpy() * d).sum(), rtol=1e-5)


def test_bad_input_errors():
    v, f = bumpy_patch()
    with pytest.raises(ValueError, match="order=1"):
        fem_eigenvalues(torch.tensor(v), f, 4, order=3, mass="lumped")
    with pytest.raises(ValueError, match="shape"):
        fem_eigenvalues(torch.tensor(v)[None], f, 4)
    with pytest.raises(TypeError, match="torch.Tensor"):
        fem_eigenvalues(v, f, 4)
    with pytest.raises(ValueError, match="k=30"):
        fem_eigenvalues(torch.tensor(v), f, 30)
