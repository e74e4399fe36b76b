"""Planar isospectralization (Cosmo et al. 2019, planar case) and the fixed regularisers."""

import numpy as np
import pytest
import torch
import trimesh
from scipy.linalg import orthogonal_procrustes

from spec2shape.baselines import (
    IsospectralizationConfig,
    PlanarIsospectralizationConfig,
    isospectralize,
    isospectralize_planar,
)
from spec2shape.baselines.isospectralization import MeshOperators
from spec2shape.baselines.planar_isospectralization import signed_areas
from spec2shape.sources.synthetic.contours import star_contour
from spec2shape.spectral.autograd import fem_eigenvalues
from spec2shape.spectral.planar import polygon_area, triangulate_polygon

N_BOUNDARY = 32


@pytest.fixture(scope="module")
def drum():
    """A star-shaped drum (71 vertices), a smooth in-plane perturbation of it, its spectrum."""
    boundary = star_contour(np.array([0.0, 0.12]), np.array([0.0, 0.06]), 1.0, N_BOUNDARY)
    v, f = triangulate_polygon(boundary, max_area=np.pi / 60)
    x, y = v.T
    start = np.c_[1.06 * x + 0.04 * y * y, y / 1.06]
    mu = fem_eigenvalues(torch.tensor(v), f, 10, order=2, boundary="dirichlet").numpy()
    return v, f, start, mu


def boundary_distance(a, b):
    """Largest boundary-vertex distance after the best rigid motion (rotation or reflection)."""
    a = a[:N_BOUNDARY] - a[:N_BOUNDARY].mean(0)
    b = b[:N_BOUNDARY] - b[:N_BOUNDARY].mean(0)
    r, _ = orthogonal_procrustes(a, b)
    return float(np.abs(a @ r - b).max())


@pytest.mark.slow  # ~10 s idle, ~18 s under load
def test_recovers_a_perturbed_drum_from_its_dirichlet_spectrum(drum):
    v, f, start, mu = drum
    cfg = PlanarIsospectralizationConfig(k=10, steps=300)
    out = isospectralize(start, f, mu, cfg)  # (n, 2) input goes to the planar method
    assert out.vertices.shape == v.shape  # stays in the plane
    first = out.history[0]["rel_error"]
    assert first > 0.03
    assert out.rel_error < 1e-3 and out.flipped == 0
    lam = fem_eigenvalues(torch.tensor(out.vertices), f, 10, order=2, boundary="dirichlet")
    np.testing.assert_allclose(out.evals, lam.numpy(), rtol=1e-10)
    assert np.all(signed_areas(out.vertices, f) > 0)
    # The first eigenvalues fix the area (Weyl) and pull the boundary towards the target.
    assert abs(polygon_area(out.vertices[:N_BOUNDARY]) / polygon_area(v[:N_BOUNDARY]) - 1) < 5e-3
    assert boundary_distance(out.vertices, v) < boundary_distance(start, v)


def test_neumann_target_and_progress_callback(drum):
    v, f, start, _ = drum
    mu = fem_eigenvalues(torch.tensor(v), f, 6, order=1, boundary="neumann").numpy()
    rows = []
    cfg = PlanarIsospectralizationConfig(k=6, boundary="neumann", order=1, steps=60)
    out = isospectralize_planar(start, f, mu, cfg, callback=lambda s, row: rows.append(s))
    assert rows == list(range(len(out.history)))
    assert out.rel_error < 0.5 * out.history[0]["rel_error"] and out.flipped == 0


def test_flip_barrier_is_zero_on_valid_meshes_and_grows_on_flips(drum):
    from spec2shape.baselines.planar_isospectralization import _PlanarEnergies

    v, f, _, mu = drum
    cfg = PlanarIsospectralizationConfig(k=4, flip_margin=0.0)
    x = torch.tensor(v)
    energies = _PlanarEnergies(x, f, cfg)
    terms, _ = energies.terms(x, torch.tensor(mu[:4]), 1.0)
    assert terms["flip"].item() == 0.0 and energies.flipped(x) == 0
    bad = x.clone()
    inner = int(np.setdiff1d(np.arange(len(v)), np.arange(N_BOUNDARY))[0])
    nbrs = np.unique(f[(f == inner).any(1)])
    # Move an interior vertex across a neighbour: some of its triangles turn over.
    bad[inner] = 2 * x[nbrs[nbrs != inner][0]] - x[inner]
    assert energies.flipped(bad) > 0
    areas = energies.orientation * signed_areas(bad, energies.faces) / energies.mean_area
    want = cfg.flip_reg * 0.5 * float((np.minimum(areas.numpy(), 0) ** 2).sum())
    try:
        got = energies.terms(bad, torch.tensor(mu[:4]), 1.0)[0]["flip"].item()
    except ValueError:  # a triangle may collapse exactly; the barrier is then irrelevant
        return
    assert got == pytest.approx(want, rel=1e-12)


def test_clear_errors(drum):
    v, f, start, mu = drum
    with pytest.raises(ValueError, match="PlanarIsospectralizationConfig"):
        isospectralize(start, f, mu, IsospectralizationConfig())
    with pytest.raises(ValueError, match=r"target_evals needs 20 finite positive"):
        isospectralize_planar(start, f, mu)
    with pytest.raises(ValueError, match="folds over itself"):
        flipped = f.copy()
        flipped[0] = flipped[0, ::-1]
        isospectralize_planar(start, flipped, mu, PlanarIsospectralizationConfig(k=10))
    with pytest.raises(ValueError, match="boundary must be one of"):
        PlanarIsospectralizationConfig(boundary="free")
    s = trimesh.creation.icosphere(1)
    with pytest.raises(ValueError, match=r"IsospectralizationConfig, got Planar"):
        isospectralize(s.vertices, s.faces, np.ones(30), PlanarIsospectralizationConfig())


def test_volume_term_is_oriented_and_off_on_open_meshes():
    s = trimesh.creation.icosphere(2)
    v, f = np.asarray(s.vertices), np.asarray(s.faces)
    for faces in (f, f[:, ::-1]):  # outward and inward face order
        ops = MeshOperators(faces, len(v))
        x = torch.tensor(v)
        ops.orient_volume(x)
        assert float(ops.volume(x)) == pytest.approx(s.volume, rel=1e-12)
        # −w_v V rewards volume: its gradient points outwards, whatever the face order.
        x.requires_grad_(True)
        ops.volume(x).backward()
        assert np.all(np.einsum("ij,ij->i", x.grad.numpy(), v) > 0)
    # An open cap: no enclosed volume, whatever the origin.
    keep = (v[f][:, :, 2] > 0.2).all(1)
    cap = f[keep]
    used = np.unique(cap)
    remap = np.full(len(v), -1)
    remap[used] = np.arange(used.size)
    ops = MeshOperators(remap[cap], used.size)
    for shift in (0.0, 5.0):
        x = torch.tensor(v[used] + shift)
        ops.orient_volume(x)
        assert float(ops.volume(x)) == 0.0


@pytest.mark.slow
def test_apply_isospectralize_app_with_mesh_and_eigenvalue_targets(drum, tmp_path):
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    from omegaconf import OmegaConf

    from spec2shape.apps.run import apply
    from spec2shape.geometry.io import save_mesh

    v, f, start, mu = drum
    z = np.zeros((len(v), 1))
    save_mesh(tmp_path / "start.obj", np.c_[start, z], f)
    save_mesh(tmp_path / "drum.obj", np.c_[v, z], f)
    np.savetxt(tmp_path / "drum.txt", mu)
    app = {"name": "isospectralize", "source": str(tmp_path / "start.obj"), "k": 10,
           "boundary": "dirichlet", "config": {"steps": 40}}  # fmt: skip
    cfg = OmegaConf.create({"app": {**app, "target": str(tmp_path / "drum.obj")}})
    paths = apply(cfg, tmp_path / "mesh_target")
    numbers = json.loads(paths[-1].read_text())
    assert {p.suffix for p in paths} == {".ply", ".png", ".json"}
    assert numbers["method"] == "planar" and numbers["flipped"] == 0
    assert numbers["rel_error"] < 0.5 * numbers["start_rel_error"]
    np.testing.assert_allclose(numbers["target_evals"], mu, rtol=1e-10)
    assert numbers["seconds_optimisation"] > 0
    # The entry script, with an eigenvalue file as target and a bad override refused.
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root / "src")}
    cmd = [sys.executable, str(root / "src" / "apply.py"), "app=isospectralize",
           f"app.source={tmp_path / 'start.obj'}", f"app.target={tmp_path / 'drum.txt'}",
           "app.k=10", "+app.config.steps=5", f"hydra.run.dir={tmp_path / 'cli'}"]  # fmt: skip
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "isospectralize: wrote 3 files" in done.stdout
    assert "isospectralize" in done.stderr  # the tqdm bar
    bad = subprocess.run(cmd[:-2] + ["+app.config.stepz=5", cmd[-1]], env=env,
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert bad.returncode != 0 and "stepz" in bad.stderr
