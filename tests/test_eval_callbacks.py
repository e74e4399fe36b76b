"""Evaluation callbacks on a family with a known answer.

The dataset is a set of spheres of radius s (an icosphere scaled by s). The spectrum of a
sphere of radius s is λ(unit sphere)/s², so an oracle model that reads s back from λ1 is exact
and every error of the table and of the curves can be computed by hand:
shape error of a sphere predicted with radius s' for one of radius s = (s − s')² (all
vertices have |v| = 1 on the unit icosphere), and the relative eigenvalue error of λ(s') for
λ(s) is |s²/s'² − 1| for every i (so its cumulative curve is linear).
"""

import csv
import json
import logging
import re
from pathlib import Path

import numpy as np
import pytest
import pytorch_lightning as pl
import torch
import trimesh
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from pytorch_lightning.loggers import TensorBoardLogger
from torch import nn

from helpers.spectra import sphere_eigenvalues
from spec2shape.data.datamodules import SpectralDataModule
from spec2shape.data.store import write_dataset
from spec2shape.evaluate import evaluate
from spec2shape.evaluation.callbacks import (
    ReconstructionMetrics,
    ShapeFromSpectrumTable,
    SpectrumEstimationCurves,
    plot_cumulative_curves,
)
from spec2shape.evaluation.tables import read_results_csv, write_table
from spec2shape.training import train

LAM_UNIT = sphere_eigenvalues(9)  # unit sphere: 2 (×3), 6 (×5), 12
K = len(LAM_UNIT)
TRAIN, VAL, TEST = [1.0, 1.5, 2.0], [1.3, 1.7], [1.2, 1.9]
EPS = 0.21  # variant spectra are (1 + EPS) λ: the oracle then predicts s / sqrt(1.21) = s / 1.1


class SphereOracle(pl.LightningModule):
    """E(X) = mean vertex norm (= radius), ρ(z) = λ_unit / z², D(π(λ)) = sphere of radius
    sqrt(λ_unit1 / λ1); ``shape_gain`` / ``spectrum_gain`` bias the two outputs."""

    def __init__(self, k: int = K, use_rho: bool = True, shape_gain=1.0, spectrum_gain=1.0):
        super().__init__()
        self.save_hyperparameters()
        v = trimesh.creation.icosphere(subdivisions=3).vertices
        self.register_buffer("template", torch.as_tensor(v, dtype=torch.float32))
        self.register_buffer("lam_unit", torch.as_tensor(LAM_UNIT))
        self.rho = nn.Identity() if use_rho else None
        self.unused = nn.Parameter(torch.zeros(1))

    def encode(self, x):
        return torch.as_tensor(x, dtype=torch.float64).norm(dim=-1).mean(dim=-1, keepdim=True)

    def latent_to_spectrum(self, z):
        return self.hparams.spectrum_gain * self.lam_unit / z.double() ** 2

    def spectrum_from_shape(self, x):
        return self.latent_to_spectrum(self.encode(x))

    def shape_from_spectrum(self, evals):
        s = torch.sqrt(self.lam_unit[0] / torch.as_tensor(evals, dtype=torch.float64)[:, :1])
        return (self.hparams.shape_gain * s[:, :, None] * self.template).float()

    def test_step(self, batch, batch_idx):
        return None

    def validation_step(self, batch, batch_idx):
        return None


@pytest.fixture(scope="module")
def sphere_file(tmp_path_factory):
    ico = trimesh.creation.icosphere(subdivisions=3)
    coarse = trimesh.creation.icosphere(subdivisions=1)
    scales = TRAIN + VAL + TEST
    vertices = np.stack([s * ico.vertices for s in scales])
    evals = np.stack([LAM_UNIT / s**2 for s in scales])
    split = ["train"] * 3 + ["val"] * 2 + ["test"] * 2
    test_rows = [5, 6]
    # Variant rows: the two test spheres and one of a training sphere (row 0), which the
    # table must skip because its full-resolution target is not in the test split.
    sources = [*test_rows, 0]
    variant = {
        "vertices": [scales[r] * coarse.vertices for r in sources],
        "faces": [coarse.faces] * 3,
        "source_index": np.array(sources),
        "evals": np.stack([(1 + EPS) * evals[r] for r in sources]),
    }
    path = tmp_path_factory.mktemp("spheres") / "spheres.h5"
    write_dataset(
        path,
        vertices=vertices,
        faces=ico.faces,
        K=K,
        split=split,
        evals=evals,
        variants={"res42": variant},
        attrs={"source": "test spheres"},
    )
    return path


def _trainer(tmp_path, callbacks):
    return pl.Trainer(
        accelerator="cpu",
        devices=1,
        logger=TensorBoardLogger(tmp_path, name="tb"),
        default_root_dir=tmp_path,
        callbacks=callbacks,
        enable_progress_bar=False,
        enable_model_summary=False,
        enable_checkpointing=False,
    )


def test_shape_from_spectrum_table_hand_computed(sphere_file, tmp_path, caplog):
    other = tmp_path / "other_run"
    other.mkdir()
    write_table(
        other / "shape_from_spectrum.csv",
        ["full", "res42"],
        {"model": {"full": 3e-5, "res42": 4e-5}},
    )
    table = ShapeFromSpectrumTable(
        n_meshes=1, extra_results={"Ours without ρ": str(other), "external": {"full": 0.5}}
    )
    dm = SpectralDataModule(sphere_file, k=K, batch_size=1)
    with caplog.at_level("WARNING"):
        logged = _trainer(tmp_path, [table]).test(SphereOracle(), datamodule=dm)[0]
    assert "1 of its 3 shapes" in caplog.text
    # Full resolution: the oracle is exact; NN picks radius 1.5 for 1.2 and 2.0 for 1.9.
    nn_full = ((1.2 - 1.5) ** 2 + (1.9 - 2.0) ** 2) / 2
    # Variant: oracle radius s/1.1; NN on 1.21/s² picks radius 1.0 for 1.2, 2.0 for 1.9.
    ours_var = (1.2**2 + 1.9**2) / 2 * (1 - 1 / 1.1) ** 2
    nn_var = ((1.2 - 1.0) ** 2 + (1.9 - 2.0) ** 2) / 2
    expected = {
        ("full", "model"): 0.0,
        ("full", "nn_spectrum"): nn_full,
        ("res42", "model"): ours_var,
        ("res42", "nn_spectrum"): nn_var,
    }
    for (col, row), value in expected.items():
        assert table.results[row][col] == pytest.approx(value, abs=1e-6, rel=1e-5)
        assert logged[f"test/sfs_table/{col}/{row}"] == pytest.approx(value, abs=1e-6, rel=1e-5)
    assert table.results["Ours without ρ"] == {"full": 3e-5, "res42": 4e-5}
    # Mean shape: radius mean(TRAIN) = 1.5 on the unit sphere's vertices, for both columns.
    mean_err = ((1.2 - 1.5) ** 2 + (1.9 - 1.5) ** 2) / 2
    assert table.results["mean_shape"] == pytest.approx({"full": mean_err, "res42": mean_err})
    assert logged["test/sfs_table/full/mean_shape"] == pytest.approx(mean_err, rel=1e-5)
    # Ridge: every standardised eigenvalue is the same column u = (t − t̄) / σ_t, t = 1/s², so
    # with K copies the fit is r(t_q) = r̄ + u_q K Σ u_i (s_i − r̄) / (K Σ u_i² + w).
    t = 1 / np.array(TRAIN) ** 2
    u = (t - t.mean()) / t.std()
    w = json.loads((tmp_path / "evaluation" / "shape_from_spectrum.json").read_text())["ridge"][
        "weight"
    ]
    slope = K * (u * (np.array(TRAIN) - 1.5)).sum() / (K * (u**2).sum() + w)

    def ridge_radius(lam_scale, s):
        return 1.5 + (lam_scale / s**2 - t.mean()) / t.std() * slope

    for col, lam_scale in (("full", 1.0), ("res42", 1 + EPS)):
        by_hand = np.mean([(ridge_radius(lam_scale, s) - s) ** 2 for s in TEST])
        assert table.results["ridge"][col] == pytest.approx(by_hand, rel=1e-5)
        assert logged[f"test/sfs_table/{col}/ridge"] == pytest.approx(by_hand, rel=1e-5)

    out = tmp_path / "evaluation"
    with open(out / "shape_from_spectrum.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["method", "full", "res42"]
    assert [r[0] for r in rows[1:]] == [
        "model", "nn_spectrum", "ridge", "mean_shape", "Ours without ρ", "external"
    ]  # fmt: skip
    assert float(rows[2][1]) == pytest.approx(nn_full, rel=1e-5)
    assert rows[6][2] == ""  # external row has no res42 value
    meta = json.loads((out / "shape_from_spectrum.json").read_text())
    assert meta["k"] == K and meta["use_rho"] is True
    assert meta["n_shapes"] == {"full": 2, "res42": 2}
    md = (out / "shape_from_spectrum.md").read_text()
    # Printed at the scale of the median entry (≈0.02 here: ×1e-2), in the data's units.
    assert md.startswith("Shape-from-spectrum error, ×1e-2 m²")
    assert f"| NN (spectrum) | {nn_full * 1e2:.2f} | {nn_var * 1e2:.2f} |" in md
    # One example per column, target / ours / nn, loadable and with the right radius.
    plys = sorted(p.name for p in (out / "meshes").glob("*.ply"))
    assert plys == sorted(
        f"{c}_{r}_{t}.ply" for c, r in (("full", 5), ("res42", 5)) for t in ("target", "ours", "nn")
    )
    nn_mesh = trimesh.load(out / "meshes" / "res42_5_nn.ply", process=False)
    np.testing.assert_allclose(np.linalg.norm(nn_mesh.vertices, axis=1), 1.0, rtol=1e-6)


def test_spectrum_estimation_curves(sphere_file, tmp_path):
    curves_cb = SpectrumEstimationCurves(max_shapes=5)
    dm = SpectralDataModule(sphere_file, k=K, batch_size=2)
    logged = _trainer(tmp_path, [curves_cb]).test(SphereOracle(), datamodule=dm)[0]
    curves = curves_cb.curves
    i = np.arange(1, K + 1)
    # NN in latent space: radius 1.2 → 1.0 (error 0.44 per eigenvalue), 1.9 → 2.0 (0.0975).
    slope = (abs(1.2**2 / 1.0**2 - 1) + abs(1.9**2 / 2.0**2 - 1)) / 2
    for test_set in ("vertex_subset", "resampled"):
        np.testing.assert_allclose(curves[test_set, "ours"], 0.0, atol=1e-5)
        np.testing.assert_allclose(curves[test_set, "nn_latent"], slope * i, rtol=1e-5)
        for method in ("belkin", "local_triangulation"):
            c = curves[test_set, method]
            assert np.all(np.diff(c) >= 0) and np.isfinite(c).all()
            # ~128 points on a sphere: the first eigenvalues are within tens of percent.
            assert c[2] / 3 < 0.5, (test_set, method, c)
        assert logged[f"test/spectrum_error/{test_set}/nn_latent"] == pytest.approx(
            slope * K, rel=1e-5
        )
    out = tmp_path / "evaluation"
    with open(out / "spectrum_curves.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 * 4 * K
    with open(out / "spectrum_curves_summary.csv") as fh:
        summary = {(r["test_set"], r["method"]): r for r in csv.DictReader(fh)}
    assert float(summary["vertex_subset", "nn_latent"]["mean_total_error"]) == pytest.approx(
        slope * K, rel=1e-5
    )
    assert summary["vertex_subset", "nn_latent"]["n_shapes"] == "2"
    assert (out / "spectrum_curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_curves_without_rho_skip_ours(sphere_file, tmp_path):
    cb = SpectrumEstimationCurves(methods=("ours", "nn_latent"))
    dm = SpectralDataModule(sphere_file, k=K, batch_size=2)
    _trainer(tmp_path, [cb]).test(SphereOracle(use_rho=False), datamodule=dm)
    assert {m for _, m in cb.curves} == {"nn_latent"}


def test_plot_labels_and_legend():
    curve = 0.1 * np.arange(1, 6)
    fig = plot_cumulative_curves(
        {("vertex_subset", "belkin"): curve, ("resampled", "belkin"): 2 * curve}, n_shapes=3
    )
    ax0, ax1 = fig.axes
    assert ax0.get_xlabel() == "eigenvalue index i"
    assert ax0.get_ylabel() == "cumulative relative error"
    assert [t.get_text() for t in ax0.get_legend().get_texts()] == ["Belkin et al. 2009: 0.5"]
    assert [t.get_text() for t in ax1.get_legend().get_texts()] == ["Belkin et al. 2009: 1"]


def test_reconstruction_metrics_mean_over_validation_shapes(sphere_file, tmp_path):
    # Biased oracle: shapes 10 % too large → error (0.1 s)²; spectra 5 % too large →
    # relative error 0.05 per eigenvalue, 0.05·k per shape.
    dm = SpectralDataModule(sphere_file, k=K, batch_size=1)
    model = SphereOracle(shape_gain=1.1, spectrum_gain=1.05)
    logged = _trainer(tmp_path, [ReconstructionMetrics()]).validate(model, datamodule=dm)[0]
    expected = sum((0.1 * s) ** 2 for s in VAL) / len(VAL)
    assert logged["val/shape_from_spectrum_error"] == pytest.approx(expected, rel=1e-5)
    assert logged["val/spectrum_error"] == pytest.approx(0.05 * K, rel=1e-5)


# ---------------------------------------------------------------------------------------------
# Integration: train(cfg) → checkpoint → evaluate(cfg) reproduces the logged test metric.
# ---------------------------------------------------------------------------------------------
ROOT = Path(__file__).resolve().parents[1]
CONF = str(ROOT / "conf")


@pytest.fixture(scope="module")
def tiny_spheres(tmp_path_factory):
    """24 spheres (42 vertices) of random radius, analytic spectra, 16/4/4 split, and a
    12-vertex variant of every test sphere whose spectrum is 3 % off."""
    ico, coarse = trimesh.creation.icosphere(subdivisions=1), trimesh.creation.icosphere(0)
    radius = np.random.default_rng(0).uniform(0.7, 1.3, 24)
    evals = LAM_UNIT[None, :] / radius[:, None] ** 2
    test_rows = np.arange(20, 24)
    variant = {
        "vertices": [radius[r] * coarse.vertices for r in test_rows],
        "faces": [coarse.faces] * 4,
        "source_index": test_rows,
        "evals": 1.03 * evals[test_rows],
    }
    path = tmp_path_factory.mktemp("tiny") / "tiny.h5"
    return write_dataset(
        path,
        vertices=radius[:, None, None] * ico.vertices[None],
        faces=ico.faces,
        K=K,
        split=["train"] * 16 + ["val"] * 4 + ["test"] * 4,
        evals=evals,
        variants={"res12": variant},
        attrs={"source": "test"},
    )


def _compose(name, overrides):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose(name, overrides=overrides)


COMMON = [
    "trainer.accelerator=cpu",
    "trainer.enable_progress_bar=false",
    "trainer.enable_model_summary=false",
    "logger=csv",
]


@pytest.mark.slow
def test_eval_reproduces_training_test_metric(tiny_spheres, tmp_path, caplog):
    train_dir = tmp_path / "train"
    cfg = _compose(
        "train",
        [
            f"data.path={tiny_spheres}",
            f"paths.output_dir={train_dir}",
            "data.batch_size=8",
            "model.k=4",
            "trainer.max_epochs=2",
            "callbacks=[default,evaluation]",
            "callbacks.spectrum_estimation_curves.max_shapes=2",
            "callbacks.spectrum_estimation_curves.methods=[ours,nn_latent]",
            "+callbacks.recon_metrics._target_=spec2shape.evaluation.callbacks.ReconstructionMetrics",
            *COMMON,
        ],
    )
    metrics = train(cfg)
    # The torchmetrics accumulation agrees with the model's own epoch mean of the same error.
    assert metrics["val/shape_from_spectrum_error"] == pytest.approx(
        metrics["val/sfs_error"], rel=1e-5
    )
    # What Hydra would have saved in the run directory.
    (train_dir / ".hydra").mkdir()
    OmegaConf.save(cfg, train_dir / ".hydra" / "config.yaml")
    ckpt = next((train_dir / "checkpoints").glob("epoch_*.ckpt"))

    eval_dir = tmp_path / "eval"
    ecfg = _compose(
        "eval",
        [
            f"ckpt_path={ckpt}",
            f"paths.output_dir={eval_dir}",
            "callbacks.spectrum_estimation_curves.max_shapes=2",
            "callbacks.spectrum_estimation_curves.methods=[ours,nn_latent]",
            *COMMON,
        ],
    )
    caplog.set_level(logging.INFO)
    emetrics = evaluate(ecfg)
    # The closing lines' baselines (HeadlineBaselines, evaluation.summary) are Table 1's
    # rows: one implementation, scored with the same metric on the same test split.
    for row in ("mean_shape", "nn_spectrum", "ridge"):
        assert emetrics[f"test/baseline/{row}"] == pytest.approx(
            emetrics[f"test/sfs_table/full/{row}"], rel=1e-5
        )
    assert re.search(rf"ridge λ → X\s+{emetrics['test/baseline/ridge']:.4g}", caplog.text)
    assert ecfg.data.path == str(tiny_spheres)  # restored from the training run
    assert emetrics["test/sfs_error"] == pytest.approx(metrics["test/sfs_error"], rel=1e-6)
    assert emetrics["test/sfs_table/full/model"] == pytest.approx(
        metrics["test/sfs_error"], rel=1e-5
    )
    # Same tables from the training run's test and from eval.
    _, train_rows = read_results_csv(train_dir / "evaluation" / "shape_from_spectrum.csv")
    _, eval_rows = read_results_csv(eval_dir / "evaluation" / "shape_from_spectrum.csv")
    for row in ("model", "nn_spectrum"):
        for col in ("full", "res12"):
            assert eval_rows[row][col] == pytest.approx(train_rows[row][col], rel=1e-6)
    assert (eval_dir / "evaluation" / "spectrum_curves.png").is_file()
    assert (eval_dir / "eval_config.yaml").is_file()
    # callbacks=evaluation includes the distribution-shift table: its D(π(λ)) on the test
    # split is the model's own test error.
    assert emetrics["test/shift/test/model"] == pytest.approx(metrics["test/sfs_error"], rel=1e-5)


def test_eval_rejects_missing_checkpoint(tmp_path):
    ecfg = _compose("eval", [f"ckpt_path={tmp_path}/nope.ckpt", f"paths.output_dir={tmp_path}"])
    with pytest.raises(FileNotFoundError, match="nope.ckpt' does not exist; pass ckpt_path="):
        evaluate(ecfg)


def test_points_table_baselines_use_independent_clouds_and_print_the_floor(sphere_file, tmp_path):
    """Points mode: NN / mean shape / floor clouds are an independent vertex subset; the
    floor is the Chamfer error of the test shape itself through that other subset."""
    from scipy.spatial import cKDTree

    table = ShapeFromSpectrumTable(n_meshes=0)
    dm = SpectralDataModule(
        sphere_file, k=K, batch_size=2, mode="points", points_from="vertices", n_points=0.3
    )
    _trainer(tmp_path, [table]).test(SphereOracle(), datamodule=dm)
    ico = trimesh.creation.icosphere(subdivisions=3).vertices
    test_idx = dm._datasets["test"].fixed
    other = table._cloud_index
    assert len(other) == len(test_idx) and not np.array_equal(other, test_idx)

    def chamfer(a, b):  # squared nearest-neighbour distances, both directions (scipy)
        return (cKDTree(b).query(a)[0] ** 2).mean() + (cKDTree(a).query(b)[0] ** 2).mean()

    floor = np.mean([chamfer(s * ico[test_idx], s * ico[other]) for s in TEST])
    assert table.results["sampling_floor"]["full"] == pytest.approx(floor, rel=1e-5)
    assert table.results["sampling_floor"]["res42"] == pytest.approx(floor, rel=1e-5)
    assert floor > 0
    # NN picks radius 1.5 for 1.2 and 2.0 for 1.9, answered through the other subset.
    nn = np.mean([chamfer(r * ico[other], s * ico[test_idx]) for r, s in ((1.5, 1.2), (2.0, 1.9))])
    assert table.results["nn_spectrum"]["full"] == pytest.approx(nn, rel=1e-5)
    mean = np.mean([chamfer(1.5 * ico[other], s * ico[test_idx]) for s in TEST])
    assert table.results["mean_shape"]["full"] == pytest.approx(mean, rel=1e-5)
