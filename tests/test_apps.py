"""The applications over a tiny trained run: each can fail on a wrong result.

The fixture trains a small mesh model for a few hundred steps on ellipsoids (icosphere,
162 vertices, spectra by cubic FEM) and saves it as src/train.py would (checkpoint +
.hydra/config.yaml), so the same run serves the plain functions and ``apply``.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import torch
import trimesh
from omegaconf import OmegaConf

from helpers.runs import save_run
from spec2shape.apps import editing, exploration
from spec2shape.apps.matching import match_from_spectrum
from spec2shape.apps.point_spectrum import estimate_point_spectrum
from spec2shape.apps.run import apply
from spec2shape.apps.shape_from_spectrum import decode_spectrum, encode_shape, super_resolve
from spec2shape.apps.style_transfer import style_transfer
from spec2shape.apps.summary import apply_summary
from spec2shape.data.store import write_dataset
from spec2shape.geometry.io import save_mesh
from spec2shape.models import SpectralAutoencoder
from spec2shape.runs import open_run
from spec2shape.runs.inputs import load_shape, load_spectrum, write_eigenvalues
from spec2shape.spectral import mesh_spectrum

MLP = "spec2shape.models.components.mlp."
K, LATENT = 6, 4


def _model(n):
    mesh = {"n_vertices": n, "dim": 3, "latent_dim": LATENT}
    small = {"hidden": [32, 32]}
    return SpectralAutoencoder(
        encoder={"_target_": MLP + "MeshEncoder", **mesh, "hidden": [64]},
        decoder={"_target_": MLP + "MeshDecoder", **mesh, "hidden": [64]},
        pi={"_target_": MLP + "SpectralMLP", "in_features": K, "out_features": LATENT, **small},
        rho={"_target_": MLP + "SpectralMLP", "in_features": LATENT, "out_features": K, **small},
        k=K,
        latent_dim=LATENT,
        n_vertices=n,
        shape_normalization="vertex",
    )


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """(run dir, RunData, model): 36 spheroids with semi-axes (a, a, c), a, c ∈ [0.7, 1.3]
    (two parameters that the spectrum determines), 30 for training."""
    root = tmp_path_factory.mktemp("run")
    ico = trimesh.creation.icosphere(subdivisions=2)
    rng = np.random.default_rng(0)
    a, c = rng.uniform(0.7, 1.3, (2, 36))
    axes = np.stack([a, a, c], axis=1)
    vertices = axes[:, None, :] * ico.vertices[None]
    evals = np.stack([mesh_spectrum(v, ico.faces, k=K) for v in vertices])
    split = ["train"] * 30 + ["test"] * 6
    write_dataset(
        root / "ellipsoids.h5", vertices=vertices, faces=ico.faces, K=K, split=split, evals=evals,
        attrs={"length_unit": "cm"},
    )  # fmt: skip
    torch.manual_seed(0)
    model = _model(len(ico.vertices))
    train = torch.as_tensor(vertices[:30], dtype=torch.float32)
    lam = torch.as_tensor(evals[:30], dtype=torch.float32)
    model.set_shape_stats(train)
    model.set_spectrum_stats(evals[:30])
    model.hparams.alpha = 1.0  # spectral terms as strong as ℓ_X for this tiny fit
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    model.train()
    for _ in range(300):
        opt.zero_grad()
        model._losses({"vertices": train, "evals": lam})["loss"].backward()
        opt.step()
    model.hparams.alpha = 1e-4
    save_run(root, model, "ellipsoids.h5", K)
    trained = open_run(root / "checkpoints" / "last.ckpt")
    return root, trained.data(), trained.model


# ------------------------------------------------------------- 1. shape from spectrum
def test_shape_from_spectrum_beats_the_mean_and_reports_fem(run):
    _, data, model = run
    test = data.rows("test")
    errors = [
        ((decode_spectrum(model, data.evals[r]) - data.vertices[r]) ** 2).sum(1).mean()
        for r in test
    ]
    mean_shape = data.train_vertices().mean(0)
    baseline = [((mean_shape - data.vertices[r]) ** 2).sum(1).mean() for r in test]
    assert np.mean(errors) < 0.5 * np.mean(baseline)
    res = super_resolve(model, data.evals[test[0]], data.faces)
    np.testing.assert_allclose(res["fem"], mesh_spectrum(res["vertices"], data.faces, k=K))
    assert res["error_fem"] > 0 and res["rho"].shape == (K,)


def test_spectrum_inputs_from_mesh_file_eigen_file_and_test_index(run, tmp_path):
    _, data, _ = run
    row = data.test_row(2)
    mesh = tmp_path / "shape.obj"
    save_mesh(mesh, data.vertices[row], data.faces)
    from_mesh = load_spectrum(mesh, K, data)
    np.testing.assert_allclose(from_mesh.evals, data.evals[row], rtol=1e-6)
    write_eigenvalues(tmp_path / "ev.txt", data.evals[row])
    np.testing.assert_array_equal(load_spectrum(tmp_path / "ev.txt", K).evals, data.evals[row])
    assert load_spectrum("test:2", K, data).row == row


# ------------------------------------------------------------- 2. style transfer
def test_style_transfer_lowers_the_distance_to_the_style(run):
    _, data, model = run
    style, pose = data.test_row(0), data.test_row(3)
    out = style_transfer(model, data.evals[style], data.vertices[pose], w=0.01, steps=200)
    before = np.abs(out.pose_rho - data.evals[style]).sum()
    after = np.abs(out.rho - data.evals[style]).sum()
    assert after < 0.5 * before
    assert out.objective[-1] < out.objective[0]


def test_style_transfer_with_the_fem_spectrum_in_the_loop(run):
    """spectrum="fem": the objective at the start is the FEM residual of D(E(X_pose)),
    checked against mesh_spectrum; the descent lowers the result's own FEM distance to the
    style; it needs faces, and a batch is solved as each pair alone."""
    _, data, model = run
    style, pose = data.evals[data.test_row(0)], data.vertices[data.test_row(3)]
    with pytest.raises(ValueError, match="needs the decoder's faces"):
        style_transfer(model, style, pose, spectrum="fem")
    kw = {"spectrum": "fem", "faces": data.faces, "fem_order": 1, "w": 0.01, "lr": 0.02}
    out = style_transfer(model, style, pose, steps=40, **kw)
    z, _ = encode_shape(model, pose)
    with torch.no_grad():
        start = model.decode(torch.as_tensor(z[None]).float())[0].double().numpy()
    fem = lambda v: mesh_spectrum(v, data.faces, k=K, order=1, normalize="none")  # noqa: E731
    std = model.spectrum_std.double().numpy()
    np.testing.assert_allclose(
        out.objective[0], (((style - fem(start)) / std) ** 2).sum(), rtol=1e-4
    )
    assert out.objective[-1] < 0.5 * out.objective[0]
    before = np.abs(fem(start) - style).sum()
    assert np.abs(fem(out.vertices) - style).sum() < before
    rows = data.rows("test")
    batch = style_transfer(model, data.evals[rows[:2]], data.vertices[rows[3:5]], steps=5, **kw)
    alone = style_transfer(model, data.evals[rows[1]], data.vertices[rows[4]], steps=5, **kw)
    np.testing.assert_allclose(batch.latent[1], alone.latent, atol=1e-5)


def test_a_batch_of_pairs_is_solved_as_each_pair_alone(run):
    _, data, model = run
    rows = data.rows("test")
    styles, poses = data.evals[rows[:3]], data.vertices[rows[3:6]]
    batch = style_transfer(model, styles, poses, w=0.1, steps=30)
    for i in range(3):
        alone = style_transfer(model, styles[i], poses[i], w=0.1, steps=30)
        np.testing.assert_allclose(batch.latent[i], alone.latent, atol=1e-5)


# Adam's steps have size ~lr whatever the gradient's scale, so near the minimum it jitters by
# a fraction of lr; L-BFGS converges to the minimiser itself.
@pytest.mark.parametrize("optimizer, lr, atol", [("adam", 1e-2, 1e-3), ("lbfgs", 1.0, 1e-5)])
def test_style_transfer_with_infinite_weight_returns_the_pose_code(run, optimizer, lr, atol):
    _, data, model = run
    pose = data.vertices[data.test_row(3)]
    style = data.evals[data.test_row(0)]
    z, _ = encode_shape(model, pose)
    free = style_transfer(model, style, pose, w=0.0, steps=50, lr=lr, optimizer=optimizer)
    assert np.abs(free.latent - z).max() > 50 * atol  # without the proximity term v moves
    out = style_transfer(model, style, pose, w=1e8, steps=50, lr=lr, optimizer=optimizer)
    np.testing.assert_allclose(out.latent, z, atol=atol)
    assert all(p.requires_grad for p in model.parameters())  # weights unfrozen afterwards


# ------------------------------------------------------------- 3. exploration
@pytest.mark.parametrize("space", ["latent", "spectrum"])
def test_grid_corners_reproduce_the_inputs(run, space):
    _, data, model = run
    lam = data.evals[data.rows("test")[:4]]
    grid = exploration.explore_grid(model, lam, n=3, space=space)
    expected = decode_spectrum(model, lam)
    for c, (i, j) in enumerate([(0, 0), (0, 2), (2, 0), (2, 2)]):
        np.testing.assert_allclose(grid[i, j], expected[c], atol=1e-5)
    path = exploration.explore_path(model, lam[0], lam[1], steps=3, space=space)
    np.testing.assert_allclose(path[[0, -1]], expected[:2], atol=1e-5)


def test_bilinear_blend_is_exact():
    c = np.array([[0.0, 0], [1, 0], [0, 1], [1, 1]])
    grid = exploration.bilinear(c, 3)
    np.testing.assert_allclose(grid[1, 1], [0.5, 0.5])
    np.testing.assert_allclose(grid[0, 1], [0.5, 0.0])
    with pytest.raises(ValueError, match="4, D"):
        exploration.bilinear(c[:3], 3)


# ------------------------------------------------------------- 4. spectrum editing
def test_zero_edit_returns_shape_from_spectrum(run):
    _, data, model = run
    lam = data.evals[data.test_row(1)]
    out = editing.decode_edit(model, lam, [])
    np.testing.assert_array_equal(out["mu"], lam)
    np.testing.assert_allclose(out["vertices"], decode_spectrum(model, lam), atol=1e-6)
    edited = editing.decode_edit(model, lam, [editing.low_pass(K, 3, 0.7)])
    assert np.abs(edited["vertices"] - out["vertices"]).max() > 1e-4


def test_refined_edit_through_apply_reports_the_ablation(run, tmp_path):
    root, _, _ = run
    app = {
        "name": "editing", "input": "test:0", "decimate": None, "preset": "low_pass", "n": 2,
        "gain": 0.8, "bands": [], "order": "sort", "sweep_gains": [], "evaluate_shapes": 2,
        "refine": True, "refine_target": "relative", "refine_vertices": True,
        "refine_latent_steps": 3, "refine_vertex_steps": 4, "refine_order": 1,
        "refine_vertex_lr": 0.004, "refine_smoothness": 10.0, "refine_diffusion": 10.0,
        "refine_flip_barrier": 1.0,
    }  # fmt: skip
    cfg = OmegaConf.create({"ckpt_path": str(root / "checkpoints" / "last.ckpt"), "app": app})
    paths = apply(cfg, tmp_path)
    assert "refined.ply" in {p.name for p in paths}
    numbers = json.loads(paths[-1].read_text())
    refined = numbers["refined"]
    assert refined["steps"] == 7 and refined["misfit"]["end"] <= refined["misfit"]["start"]
    assert [b["band"] for b in refined["bands_realised"]] == [[1, 2]]
    assert numbers["units"]["refined.rest_drift"] == "unit-free (|Δλ|/λ)"
    methods = numbers["evaluation"]["methods"]
    assert list(methods) == ["D(π(μ))", "latent refinement", "latent + vertex correction"]
    assert methods["latent refinement"]["steps"] == 3
    assert methods["latent + vertex correction"]["steps"] == 7
    assert numbers["evaluation"]["bands"] == methods["D(π(μ))"]["bands"]


# ------------------------------------------------------------- 5. point-cloud spectrum
def test_mesh_checkpoint_refuses_point_clouds(run, tmp_path):
    _, data, model = run
    cloud = tmp_path / "cloud.ply"
    trimesh.PointCloud(data.vertices[0]).export(cloud)
    with pytest.raises(ValueError, match="point cloud but the checkpoint is a mesh model"):
        load_shape(cloud, "mesh", data.vertices.shape[1], data)
    with pytest.raises(ValueError, match="needs a point-cloud \\(PointNet\\) checkpoint"):
        estimate_point_spectrum(model, data.vertices[0])


# ------------------------------------------------------------- 6. matching
def test_matching_a_shape_with_itself_is_the_identity(run):
    _, data, model = run
    row = data.test_row(0)
    v, lam = data.vertices[row], data.evals[row]
    perm = np.random.default_rng(1).permutation(len(v))
    inverse = np.argsort(perm)
    out = match_from_spectrum(
        model, v, lam, v[perm], lam, data.faces, inverse[data.faces], k0=8, k1=20
    )
    assert np.mean(out["p2p"] == inverse) > 0.99


# ------------------------------------------------------------- bad inputs
def test_bad_inputs_name_the_input_and_the_fix(run, tmp_path):
    _, data, model = run
    with pytest.raises(FileNotFoundError, match="'nowhere.obj' does not exist"):
        load_spectrum("nowhere.obj", K, data)
    np.save(tmp_path / "short.npy", np.arange(1.0, K))
    with pytest.raises(ValueError, match=f"short.npy: holds {K - 1} eigenvalues .*k={K}"):
        load_spectrum(tmp_path / "short.npy", K)
    with pytest.raises(ValueError, match="the model maps k=6"):
        decode_spectrum(model, np.arange(1.0, 4.0))
    with pytest.raises(ValueError, match="test:99 is out of range"):
        load_spectrum("test:99", K, data)
    low = trimesh.creation.icosphere(subdivisions=1)
    save_mesh(tmp_path / "low.ply", low.vertices, low.faces)
    with pytest.raises(ValueError, match="training connectivity \\(162 vertices\\)"):
        load_shape(tmp_path / "low.ply", "mesh", 162, data)


# ------------------------------------------------------------- entry point
@pytest.mark.parametrize(
    "app, options",
    [
        ("shape_from_spectrum", {"input": "test:1", "decimate": 60, "truth": None}),
        (
            "style_transfer",
            {
                "style": "test:0",
                "pose": "test:1",
                "decimate": None,
                "w": 0.1,
                "steps": 20,
                "lr": 0.01,
                "weighting": "std",
                "optimizer": "adam",
                "init": "spectrum",
                "evaluate_pairs": 0,
                "seed": 0,
            },
        ),
        (
            "exploration",
            {
                "inputs": ["test:0", "test:1", "test:2", "test:3"],
                "decimate": [60, 70, 80, 90],
                "n": 2,
                "spaces": ["latent"],
                "path_steps": 2,
            },
        ),
        (
            "editing",
            {
                "input": "test:0",
                "decimate": None,
                "preset": "band_pass",
                "n": 3,
                "gain": 1.2,
                "bands": [],
                "order": "sort",
                "sweep_gains": [0.9, 1.1],
            },
        ),
        (
            "matching",
            {
                "a": "test:0",
                "b": "test:1",
                "labels": None,
                "k0": 8,
                "k1": 16,
                "icp_iterations": 10,
                "evaluate_ict": None,
                "evaluate_dataset": True,
                "n_pairs": 1,
                "seed": 0,
            },
        ),
    ],
)
def test_apply_writes_meshes_figures_and_numbers(run, tmp_path, app, options):
    root, _, _ = run
    cfg = OmegaConf.create(
        {
            "ckpt_path": str(root / "checkpoints" / "last.ckpt"),
            "data_path": None,
            "app": {"name": app, **options},
        }
    )
    paths = apply(cfg, tmp_path)
    suffixes = {p.suffix for p in paths}
    assert {".ply", ".png", ".json"} <= suffixes and all(p.is_file() for p in paths)
    numbers = json.loads(paths[-1].read_text())
    assert numbers["app"] == app
    # numbers.json records the units: the dataset's length unit and one per result.
    assert numbers["length_unit"] == "cm"
    units = numbers["units"]
    leaves = dict(_scalar_leaves({k: v for k, v in numbers.items() if k != "config"}))
    assert set(units) <= set(leaves)
    dimensioned = {p for p in leaves if re.search(r"error|distance|displacement|deviation", p)}
    assert dimensioned and dimensioned <= set(units), sorted(dimensioned - set(units))
    for path, unit in units.items():
        leaf = path.split(".")[-1]
        if leaf.startswith("shape_error") or path.endswith("max_displacement"):
            assert unit == ("cm²" if "shape_error" in path else "cm")
    text = apply_summary(app, paths)  # what src/apply.py prints
    assert "lengths in cm" in text and str(paths[-1]) in text
    shown = list(units)[:14]
    for path in shown:
        value = leaves[path]
        if value is not None:
            assert re.search(rf"{re.escape(path)}\s+{value:.4g} {re.escape(units[path])}", text)
    if app == "shape_from_spectrum":
        assert units["shape_error"] == "cm²"
        assert units["spectral_error_rho"] == "unit-free (Σ|Δλ|/λ)"
    if app == "exploration":
        assert numbers["corner_max_deviation_latent"] < 1e-5
    if app == "style_transfer":  # the driver forwards app.init to Eq. 8
        assert numbers["options"]["init"] == "spectrum"


def _scalar_leaves(tree, prefix=""):
    """Dotted path → value of every number (or null) in a JSON tree (no lists)."""
    for key, value in tree.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from _scalar_leaves(value, path + ".")
        elif value is None or (isinstance(value, int | float) and not isinstance(value, bool)):
            yield path, value


def test_refinement_defaults_are_the_same_in_the_api_and_the_configs():
    """refine_edit's keyword defaults, app=editing's refine_* keys and the explorer's
    "make it exact" options state one choice (docs/applications.md § 4)."""
    import inspect
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    api = {k: p.default for k, p in inspect.signature(editing.refine_edit).parameters.items()}
    app = OmegaConf.load(root / "conf/app/editing.yaml")
    pairs = {
        "latent_steps": "refine_latent_steps",
        "vertex_steps": "refine_vertex_steps",
        "vertex_lr": "refine_vertex_lr",
        "smoothness": "refine_smoothness",
        "fem_order": "refine_order",
        "target": "refine_target",
        "vertex": "refine_vertices",
    }
    for name, key in pairs.items():
        assert app[key] == api[name], (key, app[key], api[name])
    exact = OmegaConf.load(root / "conf/explore.yaml").explore.exact
    for name, value in exact.items():
        assert value == api[name], (name, value, api[name])
