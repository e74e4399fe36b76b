"""The recommended model's pieces (issue 32): the ridge solver and its grouped CV against
scikit-learn, π = ridge map + blended residual, and a short training run."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from sklearn.linear_model import Ridge
from sklearn.model_selection import LeaveOneGroupOut
from sklearn.preprocessing import StandardScaler

from helpers.datasets import tiny_cfg
from spec2shape.baselines.ridge import (
    ridge_design,
    select_weight_grouped,
    select_weight_per_target,
)
from spec2shape.errors import InputError
from spec2shape.models.components import RidgeResidualMap
from spec2shape.training import train


def _problem(seed=0, n=60, p=5, q=3):
    rng = np.random.default_rng(seed)
    f = rng.normal(size=(n, p)) * rng.uniform(0.5, 3, p) + rng.normal(size=p)
    y = f @ rng.normal(size=(p, q)) + 0.3 * rng.normal(size=(n, q)) + 2.0
    return f, y, np.repeat(np.arange(6), n // 6)


def _sklearn_ridge(f, y, alpha):
    scaler = StandardScaler().fit(f)
    return scaler, Ridge(alpha=alpha).fit(scaler.transform(f), y)


@pytest.mark.parametrize("weight", [0.0, 0.7, 25.0])
def test_ridge_design_is_sklearns_ridge_on_standardised_features(weight):
    f, y, _ = _problem()
    scaler, ref = _sklearn_ridge(f, y, weight)
    q = np.random.default_rng(1).normal(size=(7, f.shape[1]))
    np.testing.assert_allclose(
        ridge_design(f, y).predict(q, weight), ref.predict(scaler.transform(q)), atol=1e-10
    )


def test_grouped_cv_is_leave_one_group_out():
    f, y, groups = _problem()
    grid = (1e-3, 1e-1, 1.0, 10.0)
    best, errors = select_weight_grouped(f, y, groups, grid)
    for r in grid:
        per_group = []
        for fit, out in LeaveOneGroupOut().split(f, y, groups):
            scaler, ref = _sklearn_ridge(f[fit], y[fit], len(fit) * r)
            pred = ref.predict(scaler.transform(f[out]))
            per_group.append(((pred - y[out]) ** 2).sum(axis=1).mean())
        assert errors[r] == pytest.approx(np.mean(per_group), rel=1e-9)
    assert best == min(grid, key=lambda r: errors[r])


def test_per_target_cv_is_leave_one_group_out_column_by_column():
    f, y, groups = _problem()
    y = y * np.array([1.0, 0.1, 3.0]) + np.random.default_rng(2).normal(size=y.shape) * [0, 2, 0]
    grid = (1e-3, 1e-1, 1.0, 10.0)
    best, error = select_weight_per_target(f, y, groups, grid)
    ref = np.zeros((len(grid), y.shape[1]))
    for i, r in enumerate(grid):
        for fit, out in LeaveOneGroupOut().split(f, y, groups):
            scaler, model = _sklearn_ridge(f[fit], y[fit], len(fit) * r)
            ref[i] += ((model.predict(scaler.transform(f[out])) - y[out]) ** 2).mean(axis=0)
    ref /= len(np.unique(groups))
    np.testing.assert_array_equal(best, np.asarray(grid)[ref.argmin(axis=0)])
    np.testing.assert_allclose(error, ref.min(axis=0), rtol=1e-9)
    assert len(set(best)) > 1  # the noisy column takes a larger weight than the clean ones
    # a per-column weight vector is scikit-learn's Ridge with one alpha per target
    scaler, model = _sklearn_ridge(f, y, len(f) * best)
    np.testing.assert_allclose(
        ridge_design(f, y).predict(f[:5], len(f) * best),
        model.predict(scaler.transform(f[:5])),
        atol=1e-10,
    )


def test_grouped_cv_input_errors():
    f, y, groups = _problem()
    with pytest.raises(InputError, match="2 distinct groups"):
        select_weight_grouped(f, y, np.zeros(len(f)))
    with pytest.raises(InputError, match="groups must have shape"):
        select_weight_grouped(f, y, groups[:-1])


def _spectra_and_codes(seed=0, n=48, k=6, m=4):
    """Eigenvalues of random boxes-like scalings and codes exactly linear in λ^{-1/2}."""
    rng = np.random.default_rng(seed)
    lam = rng.uniform(1, 4, (n, 1)) * np.arange(1, k + 1) * rng.uniform(0.8, 1.25, (n, k))
    codes = lam**-0.5 @ rng.normal(size=(k, m)) + 0.5
    return lam, codes, np.repeat(np.arange(4), n // 4)


def test_ridge_map_without_residual_is_the_ridge_of_the_transformed_spectrum():
    lam, codes, groups = _spectra_and_codes()
    codes = codes + 0.05 * np.random.default_rng(3).normal(size=codes.shape)
    pi = RidgeResidualMap(lam.shape[1], codes.shape[1], residual=False, weights=(1e-2, 1.0))
    pi.fit_to_codes(lam, codes, groups)
    best, _ = select_weight_grouped(lam**-0.5, codes, groups, (1e-2, 1.0))
    assert float(pi.ridge_weight) == best
    scaler, ref = _sklearn_ridge(lam**-0.5, codes, len(lam) * best)
    got = pi(torch.as_tensor(lam, dtype=torch.float32)).numpy()
    np.testing.assert_allclose(got, ref.predict(scaler.transform(lam**-0.5)), atol=1e-4)


def test_inv_sqrt_recovers_codes_that_are_linear_in_lengths():
    lam, codes, groups = _spectra_and_codes()
    pi = RidgeResidualMap(lam.shape[1], codes.shape[1], residual=False).double()
    pi.fit_to_codes(lam, codes, groups)
    err = np.abs(pi(torch.as_tensor(lam)).numpy() - codes).max()
    assert err < 1e-3 * np.abs(codes).max()
    # The raw eigenvalues cannot (the codes are not linear in λ).
    raw = RidgeResidualMap(lam.shape[1], codes.shape[1], residual=False, transform="none")
    raw.double().fit_to_codes(lam, codes, groups)
    assert np.abs(raw(torch.as_tensor(lam)).numpy() - codes).max() > 10 * err


def test_residual_is_blended_in_evaluation_only():
    lam, codes, groups = _spectra_and_codes()
    pi = RidgeResidualMap(lam.shape[1], codes.shape[1], hidden=(8,)).double()
    pi.fit_to_codes(lam, codes, groups)
    x = torch.as_tensor(lam)
    linear = pi.bias + pi.features(x) @ pi.weight
    assert torch.allclose(pi(x), linear)  # the residual starts at zero
    torch.nn.init.normal_(pi.residual_net[-1].weight)
    residual = pi.residual_net(pi.features(x))
    pi.set_blend(0.25)
    with torch.no_grad():
        assert torch.allclose(pi.eval()(x), linear + 0.25 * residual)
        assert torch.allclose(pi.train()(x), linear + residual)


def test_ridge_map_errors():
    pi = RidgeResidualMap(3, 2)
    with pytest.raises(RuntimeError, match="no ridge map yet"):
        pi(torch.ones(1, 3))
    with pytest.raises(InputError, match="eigenvalues > 0"):
        pi.fit_to_codes(np.zeros((4, 3)), np.zeros((4, 2)))
    with pytest.raises(InputError, match="transform must be one of"):
        RidgeResidualMap(3, 2, transform="sqrt")


def test_recommended_trains_and_chooses_the_blend_on_validation(tiny, tmp_path):
    cfg = tiny_cfg(tiny, tmp_path, "model=recommended", "trainer.max_epochs=2", "test=false",
                   "callbacks=model_checkpoint")  # fmt: skip
    train(cfg)
    import csv

    with open(tmp_path / "csv" / "metrics.csv") as fh:
        blends = [float(r["val/pi_blend"]) for r in csv.DictReader(fh) if r.get("val/pi_blend")]
    assert len(blends) == 2 and all(b in (0.0, 0.25, 0.5, 0.75, 1.0) for b in blends)
    state = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)["state_dict"]
    assert bool(state["pi.fitted"]) and float(state["pi.blend"]) == blends[-1]


def test_recommended_needs_a_fixed_encoder(tiny, tmp_path):
    from hydra.utils import instantiate
    from omegaconf import open_dict

    cfg = tiny_cfg(tiny, tmp_path, "model=recommended")
    with open_dict(cfg):
        cfg.model.n_vertices, cfg.model.dim = 50, 3
        cfg.model.encoder = {"_target_": "spec2shape.models.components.MeshEncoder",
                             "n_vertices": 50, "dim": 3, "latent_dim": 4}  # fmt: skip
    model = instantiate(cfg.model)
    with pytest.raises(InputError, match="needs a fixed encoder"):
        model._fit_pi_to_codes(None)


def _tiny_with_remeshed_training_shapes(path, perturbation=0.05):
    """The tiny spheres (16/4/4) with identity labels and a variant ``res30`` re-meshing
    training rows 0–7 and test row 21: its spectra are the source's times a random factor
    per eigenvalue (1 ± ``perturbation``), as re-meshing perturbs them."""
    import trimesh

    from helpers.spectra import sphere_eigenvalues
    from spec2shape.data.store import write_dataset

    sphere = trimesh.creation.icosphere(subdivisions=1)
    rng = np.random.default_rng(0)
    radius = rng.uniform(0.7, 1.3, 24)
    vertices = (radius[:, None, None] * np.asarray(sphere.vertices)[None]).astype(np.float32)
    evals = sphere_eigenvalues(10, radius)
    source = np.array([0, 1, 2, 3, 4, 5, 6, 7, 21])
    factor = 1 + perturbation * rng.uniform(-1, 1, (len(source), 10))
    remeshed = np.sort(evals[source] * factor, axis=1)
    variant = {"vertices": [vertices[i][:30] for i in source],
               "faces": [np.asarray(sphere.faces)[:20] % 30 for _ in source],
               "source_index": source, "evals": remeshed}  # fmt: skip
    write_dataset(
        path, vertices=vertices, faces=np.asarray(sphere.faces), K=10, evals=evals,
        split=["train"] * 16 + ["val"] * 4 + ["test"] * 4,
        labels={"identity": np.arange(24) % 4}, variants={"res30": variant},
        attrs={"source": "test", "generator": "icosphere"},
    )  # fmt: skip
    return path, evals, variant["evals"]


def test_train_variant_evals_are_those_whose_source_trains(tmp_path):
    from spec2shape.data.datamodules import SpectralDataModule

    path, _, variant_evals = _tiny_with_remeshed_training_shapes(tmp_path / "v.h5")
    dm = SpectralDataModule(path, k=4)
    dm.setup("fit")
    lam, where = dm.train_variant_evals()
    # rows 0–7 train (at positions 0–7 of the training rows); row 21 is a test shape
    np.testing.assert_array_equal(where, np.arange(8))
    np.testing.assert_array_equal(lam, variant_evals[:8, :4])
    # per split: the test shapes are rows 20–23, so row 21 is the test split's position 1
    test = dm.split_variant_evals("test")
    assert list(test) == ["res30"] and dm.split_variant_evals("val") == {}
    np.testing.assert_array_equal(test["res30"][1], [1])
    np.testing.assert_array_equal(test["res30"][0], variant_evals[8:, :4])


def test_remeshed_rows_fit_the_ridge_part_on_the_stacked_rows(tmp_path):
    """With ``model.pi.remeshed_rows`` π's ridge map is scikit-learn's ridge on the training
    rows plus one row per re-meshed training shape (its spectrum, its source's code)."""
    path, evals, variant_evals = _tiny_with_remeshed_training_shapes(tmp_path / "v.h5")
    cfg = tiny_cfg(path, tmp_path, "model=recommended", "model.pi.residual=false",
                   "model.pi.remeshed_rows=true", "trainer.max_epochs=1", "test=false",
                   "callbacks=model_checkpoint")  # fmt: skip
    train(cfg)
    state = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)["state_dict"]
    from hydra.utils import instantiate

    from spec2shape.data.datamodules import SpectralDataModule

    dm = SpectralDataModule(path, k=4)
    dm.setup("fit")
    net = instantiate(cfg.model)
    net.load_state_dict(state)
    codes = net.encode(torch.as_tensor(dm.train_shapes())).double().numpy()
    f = np.concatenate([evals[:16, :4], variant_evals[:8, :4]]) ** -0.5
    y = np.concatenate([codes, codes[:8]])
    r = float(state["pi.ridge_weight"])
    groups = np.concatenate([np.arange(16) % 4, np.arange(8) % 4])
    assert r == select_weight_grouped(f, y, groups)[0]
    scaler, ref = _sklearn_ridge(f, y, len(f) * r)
    q = evals[16:, :4]
    net.eval()
    got = net.pi(torch.as_tensor(q, dtype=torch.float32)).detach().numpy()
    np.testing.assert_allclose(got, ref.predict(scaler.transform(q**-0.5)), rtol=1e-4, atol=1e-5)


def test_remeshed_rows_that_repeat_the_source_spectra_change_nothing():
    """Ridge with relative weights is invariant to repeating every row (N·r doubles with the
    data term, and the standardisation and the grouped CV errors are unchanged), so
    "re-meshed" rows equal to their sources leave the fitted map as it was."""
    lam, codes, groups = _spectra_and_codes()
    codes = codes + 0.05 * np.random.default_rng(3).normal(size=codes.shape)
    plain = RidgeResidualMap(lam.shape[1], codes.shape[1], residual=False).double()
    plain.fit_to_codes(lam, codes, groups)
    twice = RidgeResidualMap(lam.shape[1], codes.shape[1], residual=False).double()
    twice.fit_to_codes(np.concatenate([lam, lam]), np.concatenate([codes, codes]),
                       np.concatenate([groups, groups]))  # fmt: skip
    assert float(twice.ridge_weight) == float(plain.ridge_weight)
    np.testing.assert_allclose(twice.weight.numpy(), plain.weight.numpy(), rtol=1e-9)


def test_committed_which_model_tables_are_what_the_script_prints():
    """docs/recommended.md's generated block equals docs/results/recommended/tables.py's
    output on the committed records."""
    import importlib.util

    from helpers.datasets import ROOT

    path = ROOT / "docs" / "results" / "recommended" / "tables.py"
    spec = importlib.util.spec_from_file_location("recommended_tables", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    committed = module.committed_block(module.DOC.read_text())
    assert committed is not None, f"{module.DOC} has no generated block"
    assert committed == module.block(), (
        "docs/recommended.md differs from the records; run "
        "`python docs/results/recommended/tables.py --update`"
    )
