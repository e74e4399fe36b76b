"""Tests of the networks and of SpectralAutoencoder (plain tensors, no dataset files)."""

from __future__ import annotations

import math

import pytest
import pytorch_lightning as pl
import torch
import torch.nn.functional as F
from torch import nn

from helpers.models import model_kwargs, scaled_family
from spec2shape.models import SpectralAutoencoder
from spec2shape.models.components import MeshDecoder, MeshEncoder, PointNetEncoder, SpectralMLP


def test_spectral_mlp_layout_and_shapes():
    pi = SpectralMLP(30, 20)
    widths = [m.out_features for m in pi.modules() if isinstance(m, nn.Linear)]
    assert widths == [80, 160, 320, 640, 320, 160, 80, 20]
    # BN on the input + one BN per hidden layer, SELU per hidden layer.
    assert sum(isinstance(m, nn.BatchNorm1d) for m in pi.modules()) == 8
    assert sum(isinstance(m, nn.SELU) for m in pi.modules()) == 7
    assert isinstance(pi.net[-1], nn.Linear)  # linear output
    assert pi(torch.randn(5, 30)).shape == (5, 20)
    assert SpectralMLP(20, 30)(torch.randn(5, 20)).shape == (5, 30)
    with pytest.raises(ValueError, match=r"\(B, 30\)"):
        pi(torch.randn(5, 29))


def test_batchnorm_eval_mode_is_per_sample():
    torch.manual_seed(0)
    pi = SpectralMLP(6, 4)
    pi.train()
    for _ in range(5):  # populate running statistics
        pi(torch.randn(16, 6) * 3 + 2)
    pi.eval()
    x = torch.randn(7, 6) * 3 + 2
    full = pi(x)
    assert pi(x[:1]).shape == (1, 4)  # batch of one works in eval mode
    torch.testing.assert_close(pi(x[:1]), full[:1])
    other = torch.cat([x[:1], 100 * torch.randn(3, 6)])  # different batch companions
    torch.testing.assert_close(pi(other)[:1], full[:1])
    # In training mode the batch statistics couple the rows (sanity check of the test).
    pi.train()
    assert not torch.allclose(pi(other)[:1], pi(x)[:1])


def test_mesh_autoencoder_layout():
    enc, dec = MeshEncoder(50, 3, 30), MeshDecoder(50, 3, 30)
    assert [m.out_features for m in enc.modules() if isinstance(m, nn.Linear)] == [300, 200, 30]
    assert [m.out_features for m in dec.modules() if isinstance(m, nn.Linear)] == [200, 150]
    assert sum(isinstance(m, nn.Tanh) for m in enc.modules()) == 3
    assert sum(isinstance(m, nn.Tanh) for m in dec.modules()) == 1
    assert isinstance(dec.net[-1], nn.Linear)
    z = enc(torch.randn(4, 50, 3) * 10)
    assert z.shape == (4, 30) and z.abs().max() < 1  # tanh latent
    assert dec(z).shape == (4, 50, 3)
    assert MeshEncoder(20, 2, 8)(torch.randn(2, 20, 2)).shape == (2, 8)  # planar contours
    with pytest.raises(ValueError, match="model.n_vertices"):
        enc(torch.randn(4, 49, 3))


@pytest.mark.parametrize("activation", ["none", "relu"])
def test_pointnet_permutation_invariance(activation):
    torch.manual_seed(0)
    enc = PointNetEncoder(3, 12, point_activation=activation)
    enc.train()
    enc(torch.randn(8, 64, 3))
    enc.eval()
    x = torch.randn(3, 64, 3)
    z = enc(x)
    assert z.shape == (3, 12)
    torch.testing.assert_close(enc(x[:, torch.randperm(64)]), z)
    # Max-pooling is size agnostic: duplicating points leaves the code unchanged.
    torch.testing.assert_close(enc(torch.cat([x, x[:, :10]], dim=1)), z)
    with pytest.raises(ValueError, match="point_activation"):
        PointNetEncoder(3, 12, point_activation="gelu")


def test_loss_matches_paper_formula():
    # loss_reduction="mean" is the printed Eqs. 3-5 (tests/test_objective.py pins both).
    torch.manual_seed(0)
    model = SpectralAutoencoder(**model_kwargs(alpha=0.3, loss_reduction="mean"))
    batch = scaled_family(n_shapes=8)
    model.set_spectrum_stats(batch["evals"])
    model.set_shape_stats(batch["vertices"])
    terms = model._losses(batch)
    x, lam = batch["vertices"], batch["evals"]
    # The networks see coordinates relative to the mean shape in units of the RMS deviation.
    mean_shape = x.mean(dim=0)
    rms = (x - mean_shape).pow(2).mean().sqrt()
    z = model.encoder((x - mean_shape) / rms)
    b, n, k = x.shape[0], x.shape[1], lam.shape[1]
    recon = F.mse_loss(mean_shape + rms * model.decoder(z), x, reduction="sum") / (b * n)
    pi = F.mse_loss(model.pi(lam), z, reduction="sum") / (b * k)
    rho_out = model.spectrum_mean + model.spectrum_std * model.rho(z)
    rho = F.mse_loss(rho_out, lam, reduction="sum") / (b * k)
    torch.testing.assert_close(terms["recon"], recon)
    torch.testing.assert_close(terms["pi"], pi)
    # The buffers hold the statistics rounded from float64: float32-level differences.
    torch.testing.assert_close(terms["rho"], rho, rtol=1e-4, atol=0)
    torch.testing.assert_close(terms["loss"], recon + 0.3 * (pi + rho), rtol=1e-4, atol=0)


def test_weight_l2_adds_kernel_penalty():
    torch.manual_seed(0)
    batch = scaled_family(n_shapes=4)
    plain = SpectralAutoencoder(**model_kwargs())
    reg = SpectralAutoencoder(**model_kwargs(weight_l2=0.01))
    reg.load_state_dict(plain.state_dict())
    kernels = sum(
        (p**2).sum()
        for name, p in reg.named_parameters()
        if name.endswith("weight") and p.ndim == 2  # linear kernels only; BN weights are 1-D
    )
    diff = reg._losses(batch)["loss"] - plain._losses(batch)["loss"]
    torch.testing.assert_close(diff, 0.01 * kernels)


@pytest.mark.parametrize("detach", [False, True])
def test_lambda_gradient_reaches_encoder_unless_detached(detach):
    torch.manual_seed(0)
    model = SpectralAutoencoder(**model_kwargs(detach_latent=detach))
    terms = model._losses(scaled_family(n_shapes=4))
    (terms["pi"] + terms["rho"]).backward()
    enc_grad = sum(p.grad.abs().sum() for p in model.encoder.parameters() if p.grad is not None)
    assert (float(enc_grad) == 0.0) == detach
    assert all(p.grad is not None for p in model.pi.parameters())


def test_no_rho_has_no_rho_parameters():
    model = SpectralAutoencoder(**model_kwargs(use_rho=False))
    assert model.rho is None
    assert not [n for n, _ in model.named_parameters() if "rho" in n]
    assert not [n for n in model.state_dict() if n.startswith("rho")]
    full = SpectralAutoencoder(**model_kwargs())
    n_rho = sum(p.numel() for p in full.rho.parameters())
    assert sum(p.numel() for p in full.parameters()) - n_rho == sum(
        p.numel() for p in model.parameters()
    )
    assert "rho" not in model._losses(scaled_family(n_shapes=4))
    with pytest.raises(RuntimeError, match="use_rho=false"):
        model.spectrum_from_shape(torch.randn(2, 40, 3))


def test_interface_mismatch_is_reported():
    kw = model_kwargs()
    kw["pi"]["out_features"] = 7
    with pytest.raises(ValueError, match=r"model.pi.out_features=7"):
        SpectralAutoencoder(**kw)
    with pytest.raises(ValueError, match="recon"):
        SpectralAutoencoder(**model_kwargs(recon="l1"))
    with pytest.raises(ValueError, match="shape_normalization='vertex' needs"):
        SpectralAutoencoder(**model_kwargs(n_vertices=None))


def test_nan_loss_names_term_and_batch():
    model = SpectralAutoencoder(**model_kwargs())
    batch = scaled_family(n_shapes=4)
    batch["evals"][2, 1] = float("nan")
    with pytest.raises(FloatingPointError, match=r"batch 3: term\(s\).*'pi'.*\['evals'\]"):
        model.training_step(batch, 3)


def test_inference_api_is_batched_and_accepts_numpy():
    model = SpectralAutoencoder(**model_kwargs()).eval()
    batch = scaled_family(n_shapes=4)
    with torch.no_grad():
        assert model.shape_from_spectrum(batch["evals"].numpy()).shape == (4, 40, 3)
        assert model.spectrum_from_shape(batch["vertices"][:1]).shape == (1, 6)
        assert model.spectrum_to_latent(batch["evals"]).shape == (4, 5)
        assert model.latent_to_spectrum(torch.zeros(2, 5)).shape == (2, 6)


def _overfit(model, batch, steps, lr, eps=1e-8):
    opt = torch.optim.Adam(model.parameters(), lr=lr, eps=eps)
    model.train()
    first = None
    for _ in range(steps):
        opt.zero_grad()
        loss = model._losses(batch)["loss"]
        first = float(loss) if first is None else first
        loss.backward()
        opt.step()
    return first, float(model._losses(batch)["loss"])


def test_mesh_mlp_overfits_tiny_batch():
    torch.manual_seed(0)
    batch = scaled_family(n_shapes=16)
    model = SpectralAutoencoder(**model_kwargs(alpha=1e-2))
    model.set_spectrum_stats(batch["evals"])
    model.set_shape_stats(batch["vertices"])
    first, last = _overfit(model, batch, steps=300, lr=1e-3)
    assert last < first / 10, (first, last)
    # Shape from spectrum D(π(λ)) has learnt the family too, compared with predicting the
    # mean shape. With batch statistics (train mode) the fit is tight; eval mode uses the
    # running statistics (which lag the weights and use the unbiased variance), looser.
    x = batch["vertices"]
    baseline = model.reconstruction_error(x.mean(0, keepdim=True).expand_as(x), x).mean()
    with torch.no_grad():
        sfs_train = model.reconstruction_error(model.shape_from_spectrum(batch["evals"]), x)
        model.eval()
        sfs_eval = model.reconstruction_error(model.shape_from_spectrum(batch["evals"]), x)
    assert sfs_train.mean() < baseline / 10
    assert sfs_eval.mean() < baseline / 2


def test_pointnet_overfits_tiny_batch():
    torch.manual_seed(0)
    batch = scaled_family(n_shapes=16, n=32)
    g = torch.Generator().manual_seed(1)
    # Unordered input: every cloud is independently permuted.
    batch["points"] = torch.stack(
        [v[torch.randperm(32, generator=g)] for v in batch.pop("vertices")]
    )
    model = SpectralAutoencoder(**model_kwargs(n=32, pointnet=True, alpha=1e-2))
    model.set_spectrum_stats(batch["evals"])
    model.set_shape_stats(batch["points"])
    first, last = _overfit(model, batch, steps=300, lr=1e-3)
    assert last < first / 10, (first, last)


def test_chamfer_reconstruction_is_order_free():
    model = SpectralAutoencoder(**model_kwargs(pointnet=True))
    x, y = torch.randn(2, 40, 3), torch.randn(2, 40, 3)
    torch.testing.assert_close(
        model.reconstruction_error(x, y), model.reconstruction_error(x, y[:, torch.randperm(40)])
    )
    # Identical clouds in any order: distance 0.
    assert float(model.reconstruction_error(y[:, torch.randperm(40)], y).abs().max()) == 0.0


class _ListData(torch.utils.data.Dataset):
    def __init__(self, batch):
        self.batch = batch

    def __len__(self):
        return len(self.batch["index"])

    def __getitem__(self, i):
        return {key: v[i] for key, v in self.batch.items()}


def test_checkpoint_roundtrip_without_hydra(tmp_path):
    torch.manual_seed(0)
    data = scaled_family(n_shapes=8)
    model = SpectralAutoencoder(**model_kwargs(use_rho=True))
    model.set_spectrum_stats(data["evals"])
    model.set_shape_stats(data["vertices"])
    loader = torch.utils.data.DataLoader(_ListData(data), batch_size=4)
    trainer = pl.Trainer(
        max_steps=2,
        accelerator="cpu",
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
    )
    trainer.fit(model, loader)
    path = tmp_path / "m.ckpt"
    trainer.save_checkpoint(path)
    loaded = SpectralAutoencoder.load_from_checkpoint(path, map_location="cpu").eval()
    model.eval()
    with torch.no_grad():
        torch.testing.assert_close(
            loaded.shape_from_spectrum(data["evals"]), model.shape_from_spectrum(data["evals"])
        )
        torch.testing.assert_close(loaded.spectrum_mean, data["evals"].double().mean(0).float())
        torch.testing.assert_close(loaded.shape_offset, data["vertices"].mean(0))
    assert math.isclose(loaded.hparams.alpha, 1e-4)
