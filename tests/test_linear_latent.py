"""Parametric latent spaces: PCA and stored linear models as fixed encoder/decoder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from helpers.datasets import train_cfg
from helpers.models import linear_autoencoder
from spec2shape.data.datamodules import SpectralDataModule
from spec2shape.data.linear_model import read_linear_model, write_linear_model
from spec2shape.data.store import write_dataset
from spec2shape.models.spectral_ae import SpectralAutoencoder
from spec2shape.runs import open_run
from spec2shape.training import train

ROOT = Path(__file__).resolve().parents[1]
CONF = str(ROOT / "conf")
N_VERTICES, N_TRAIN = 15, 12


def _faces(n: int) -> np.ndarray:
    return np.stack([np.zeros(n - 2, int), np.arange(1, n - 1), np.arange(2, n)], axis=1)


def _blendshape_file(path: Path, with_model: bool = True) -> tuple[Path, dict]:
    """A tiny linear 'face model' (mean + 4 identity + 3 expression modes) and 20 shapes
    made from it, stored as data_prep/ict_facekit.py stores ICT-FaceKit."""
    rng = np.random.default_rng(1)
    mean = rng.normal(size=(N_VERTICES, 3)) * 5 + 10
    modes = rng.normal(size=(7, N_VERTICES, 3))
    ident = rng.normal(size=(20, 4))
    expr = rng.uniform(0, 1, size=(20, 3))
    vertices = mean + np.einsum("bc,cnd->bnd", np.hstack([ident, expr]), modes)
    split = ["train"] * N_TRAIN + ["val"] * 4 + ["test"] * 4
    write_dataset(
        path, vertices=vertices.astype(np.float32), faces=_faces(N_VERTICES), K=4, split=split,
        factors={"identity_weights": ident, "expression_weights": expr},
        evals=np.sort(rng.uniform(1, 10, (20, 4)), axis=1), attrs={"source": "test"},
    )  # fmt: skip
    if with_model:
        write_linear_model(path, mean, modes, ["identity_weights", "expression_weights"])
    return path, {"vertices": vertices.astype(np.float32), "coefficients": np.hstack([ident, expr])}


def _model(basis: str, latent_dim: int, normalization: str = "vertex") -> SpectralAutoencoder:
    return linear_autoencoder(basis, latent_dim, normalization=normalization)


def _fit(model: SpectralAutoencoder, dm: SpectralDataModule) -> None:
    """What SpectralAutoencoder.setup('fit') does with a datamodule."""
    model.set_shape_stats(dm.train_shapes())
    model.decoder.fit_to_data(dm, model.shape_offset, model.shape_scale, encoder=model.encoder)


@pytest.fixture
def blend(tmp_path):
    path, truth = _blendshape_file(tmp_path / "blend.h5")
    dm = SpectralDataModule(path, k=4)
    dm.setup()
    return dm, truth


@pytest.mark.parametrize("normalization", ["vertex", "global", "none"])
def test_pca_full_rank_reproduces_training_shapes(blend, normalization):
    dm, _ = blend
    x = torch.as_tensor(dm.train_shapes())
    # Centred training shapes have rank N_train − 1 (and 7 here: the generating modes).
    model = _model("pca", 7, normalization)
    _fit(model, dm)
    torch.testing.assert_close(model.decode(model.encode(x)), x, atol=2e-4, rtol=0)
    assert not list(model.encoder.parameters()) and not list(model.decoder.parameters())


def test_pca_truncation_error_is_eckart_young(blend):
    dm, _ = blend
    x = np.asarray(dm.train_shapes(), np.float64)
    model = _model("pca", 3, "none")
    _fit(model, dm)
    err = ((model.decode(model.encode(torch.as_tensor(x))).double().numpy() - x) ** 2).sum()
    # Independent: the discarded eigenvalues of the scatter matrix of the centred shapes.
    flat = x.reshape(len(x), -1)
    scatter = np.linalg.eigvalsh((flat - flat.mean(0)) @ (flat - flat.mean(0)).T)[::-1]
    assert err == pytest.approx(scatter[3:].sum(), rel=1e-3)
    # ‖Δz‖² is the mean squared vertex distance (√n scaling of the codes).
    z = model.encode(torch.as_tensor(x[:2]))
    pair = ((model.decode(z[:1]) - model.decode(z[1:])) ** 2).sum(-1).mean()
    assert float(((z[0] - z[1]) ** 2).sum()) == pytest.approx(float(pair), rel=1e-4)


def test_stored_basis_reproduces_shapes_from_their_coefficients(blend):
    dm, truth = blend
    model = _model("stored", 7)
    _fit(model, dm)
    coef = torch.as_tensor(truth["coefficients"], dtype=torch.float32)
    x = torch.as_tensor(truth["vertices"])
    torch.testing.assert_close(model.decode(coef), x, atol=5e-5, rtol=1e-6)
    # E recovers the stored coefficients of every shape, in and out of the training split.
    torch.testing.assert_close(model.encode(x), coef, atol=2e-4, rtol=0)
    stored = read_linear_model(dm.path)
    np.testing.assert_allclose(stored.coefficients, truth["coefficients"])


def test_stored_basis_needs_the_model_in_the_file(tmp_path):
    path, _ = _blendshape_file(tmp_path / "plain.h5", with_model=False)
    dm = SpectralDataModule(path, k=4)
    with pytest.raises(ValueError, match=r"plain.h5.*'linear_model'.*model=pca"):
        _fit(_model("stored", 7), dm)
    with pytest.raises(ValueError, match="factors/missing"):
        write_linear_model(
            path, np.zeros((N_VERTICES, 3)), np.zeros((1, N_VERTICES, 3)), ["missing"]
        )


def test_pca_rank_and_size_errors(blend):
    dm, _ = blend
    with pytest.raises(ValueError, match=r"latent_dim=13 must lie in \[1, min\(N_train=12"):
        _fit(_model("pca", 13), dm)
    with pytest.raises(ValueError, match="has 7 coefficients.*model.latent_dim=5"):
        _fit(_model("stored", 5), dm)
    with pytest.raises(RuntimeError, match="no basis yet"):
        _model("pca", 3).encode(torch.zeros(1, N_VERTICES, 3))


def test_ict_basis_config_reads_latent_size_from_the_file(tmp_path):
    path, truth = _blendshape_file(tmp_path / "blend.h5")
    cfg = train_cfg(tmp_path / "run", "model=ict_basis", f"data.path={path}",
                    "trainer.max_epochs=2", "callbacks=model_checkpoint", "test=false")  # fmt: skip
    train(cfg)
    assert cfg.model.latent_dim == 7
    run = open_run(tmp_path / "run" / "checkpoints" / "last.ckpt")
    # The basis travels in the checkpoint: the loaded model decodes the true coefficients.
    coef = torch.as_tensor(truth["coefficients"], dtype=torch.float32)
    torch.testing.assert_close(run.model.decode(coef), torch.as_tensor(truth["vertices"]),
                               atol=5e-5, rtol=1e-6)  # fmt: skip


@pytest.mark.slow
def test_pi_trains_on_the_pca_latent_of_the_synthetic_default(tmp_path):
    # The synthetic default (conf/data/synthetic.yaml), generated small into tmp_path.
    cfg = train_cfg(
        tmp_path / "run", "model=pca", "model.latent_dim=6", f"data.path={tmp_path / 'syn.h5'}",
        f"data.prepare_path={tmp_path / 'syn.h5'}",  # generate it there (not only the default)
        "data.prepare.n_shapes=24", "data.prepare.poses_per_style=3", "data.prepare.options.K=8",
        "data.prepare.options.workers=1", "trainer.max_epochs=8", "callbacks=model_checkpoint",
        "test=false",
        "model.optimizer.lr=1e-2",
    )  # fmt: skip
    train(cfg)
    import csv

    with open(tmp_path / "run" / "csv" / "metrics.csv") as fh:
        rows = [r for r in csv.DictReader(fh) if r.get("train/pi")]
    pi = [float(r["train/pi"]) for r in rows]
    recon = [float(r["train/recon"]) for r in rows]
    assert len(pi) == 8 and pi[-1] < 0.5 * pi[0]  # π learns the PCA codes
    # The fixed decoder: ℓ_X (the truncation error) does not train.
    assert max(recon) == pytest.approx(min(recon), rel=1e-5)
    state = torch.load(tmp_path / "run" / "checkpoints" / "last.ckpt", weights_only=False)
    assert state["state_dict"]["decoder.weight"].shape[0] == 6
    assert bool(state["state_dict"]["decoder.fitted"])


def test_encoder_gradient_norms_are_empty_for_a_fixed_encoder():
    """A parametric latent has no encoder weights: the per-term norms are skipped, not an error."""
    from spec2shape.models import SpectralAutoencoder

    model = SpectralAutoencoder.__new__(SpectralAutoencoder)
    torch.nn.Module.__init__(model)
    model.encoder = torch.nn.Identity()
    assert model.encoder_gradient_norms({"recon": torch.ones((), requires_grad=True)}, 4) == {}
