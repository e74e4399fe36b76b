"""The authors' parametrisation presets (model=mesh_mlp_authors, model=pointnet_authors)
against hand computations, and Python defaults = YAML defaults."""

from __future__ import annotations

import inspect
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf, open_dict
from torch import nn

from helpers.datasets import CONF, compose_train
from spec2shape.models import SpectralAutoencoder
from spec2shape.models.components import MeshDecoder, MeshEncoder, PointNetEncoder, SpectralMLP


def _built(preset: str, n: int = 12):
    cfg = compose_train(f"model={preset}")
    with open_dict(cfg):
        cfg.model.n_vertices, cfg.model.dim = n, 3
    return instantiate(cfg.model)


@pytest.mark.parametrize("preset", ["mesh_mlp_authors", "pointnet_authors"])
def test_preset_keras_batch_norm_and_raw_parametrisation(preset):
    model = _built(preset)
    assert model.hparams.shape_normalization == "unit"
    assert model.hparams.standardize_spectrum is False
    nets = [model.pi, model.rho] + ([model.encoder] if preset == "pointnet_authors" else [])
    norms = [m for net in nets for m in net.modules() if isinstance(m, nn.BatchNorm1d)]
    # π, ρ: input norm + 7 hidden; PointNet: 2 per-point layers.
    assert len(norms) == 16 + (2 if preset == "pointnet_authors" else 0)
    for bn in norms:
        assert bn.momentum == pytest.approx(0.01)  # Keras momentum 0.99
        assert bn.eps == pytest.approx(1e-3)
    # The default presets keep torch's batch norm.
    default = _built(preset.removesuffix("_authors"))
    assert {m.momentum for m in default.pi.modules() if isinstance(m, nn.BatchNorm1d)} == {0.1}


def test_keras_momentum_updates_running_statistics_by_hand():
    torch.manual_seed(0)
    net = SpectralMLP(2, 1, hidden=(), input_norm=True, bn_momentum=0.01, bn_eps=1e-3)
    x = torch.tensor([[1.0, 10.0], [3.0, 14.0], [5.0, 12.0]])
    net.train()
    net(x)
    bn = net.net[0]
    # running ← 0.99 running + 0.01 batch (variance unbiased, n − 1 = 2)
    assert torch.allclose(bn.running_mean, torch.tensor([0.03, 0.12]))
    assert torch.allclose(bn.running_var, 0.99 + 0.01 * torch.tensor([4.0, 4.0]))
    net.eval()
    lin = net.net[1]
    w, b = lin.weight.detach()[0], float(lin.bias.detach())
    rm, rv = bn.running_mean, bn.running_var
    q = torch.tensor([2.0, 11.0])
    by_hand = float(((q - rm) / torch.sqrt(rv + 1e-3) * w).sum()) + b
    assert float(net(q[None])[0, 0]) == pytest.approx(by_hand, rel=1e-6)


def test_glorot_uniform_weights_and_zero_biases():
    torch.manual_seed(1)
    model = _built("mesh_mlp_authors", n=100)
    linears = [m for m in model.modules() if isinstance(m, nn.Linear)]
    assert len(linears) == 3 + 2 + 8 + 8
    for m in linears:
        fan_out, fan_in = m.weight.shape
        bound = math.sqrt(6.0 / (fan_in + fan_out))
        assert float(m.weight.abs().max()) <= bound
        assert torch.count_nonzero(m.bias) == 0
    # U(−a, a) has variance a²/3 = 2 / (fan_in + fan_out); the 300 × 300 first layer has
    # 90,000 samples: relative standard error of the variance ≈ 0.5 %.
    first = model.encoder.net[0].weight
    assert float(first.var()) == pytest.approx(2.0 / sum(first.shape), rel=0.03)
    assert abs(float(first.mean())) < 3 * math.sqrt(2.0 / sum(first.shape) / first.numel())


def test_authors_forward_pass_sees_metres_by_hand():
    """Data in cm: E gets X in metres, D outputs metres (returned in cm), ρ's raw output is
    in m⁻² (returned in cm⁻²)."""
    torch.manual_seed(2)
    n, k, m = 4, 3, 2
    model = _built("mesh_mlp_authors", n=n)
    model = SpectralAutoencoder(
        **{**model.hparams, "k": k, "latent_dim": m,
           "encoder": {**model.hparams.encoder, "latent_dim": m, "hidden": [5]},
           "decoder": {**model.hparams.decoder, "latent_dim": m, "hidden": [5]},
           "pi": {**model.hparams.pi, "in_features": k, "out_features": m, "hidden": [4]},
           "rho": {**model.hparams.rho, "in_features": m, "out_features": k, "hidden": [4]}}
    )  # fmt: skip
    model.set_shape_stats(np.random.default_rng(0).normal(size=(5, n, 3)))  # no statistics
    model.set_length_unit("cm")
    model.eval()
    x = torch.randn(2, n, 3) * 10.0  # cm
    p = {name: t.detach().double().numpy() for name, t in model.state_dict().items()}
    xm = x.double().numpy().reshape(2, -1) * 0.01
    z = np.tanh(np.tanh(xm @ p["encoder.net.0.weight"].T + p["encoder.net.0.bias"])
                @ p["encoder.net.2.weight"].T + p["encoder.net.2.bias"])  # fmt: skip
    h = np.tanh(z @ p["decoder.net.0.weight"].T + p["decoder.net.0.bias"])
    out_m = (h @ p["decoder.net.2.weight"].T + p["decoder.net.2.bias"]).reshape(2, n, 3)

    # ρ by hand (eval mode: batch norm = (y − running mean) / √(running var + 1e-3) · γ + β):
    # its last linear layer's raw output is the spectrum in m⁻², the objective's unit.
    def bn(y, name):
        return ((y - p[name + ".running_mean"]) / np.sqrt(p[name + ".running_var"] + 1e-3)
                * p[name + ".weight"] + p[name + ".bias"])  # fmt: skip

    h = bn(z, "rho.net.0")
    lin = h @ p["rho.net.1.weight"].T + p["rho.net.1.bias"]
    selu = 1.0507009873554805 * np.where(lin > 0, lin, 1.6732632423543772 * np.expm1(lin))
    rho_m2 = bn(selu, "rho.net.3") @ p["rho.net.4.weight"].T + p["rho.net.4.bias"]
    with torch.no_grad():
        assert np.allclose(model.encode(x).numpy(), z, atol=1e-6)
        assert np.allclose(model(x).numpy(), out_m * 100.0, rtol=1e-5, atol=1e-5)
        zt = torch.as_tensor(z, dtype=torch.float32)
        assert np.allclose(model.rho(zt).numpy(), rho_m2, rtol=1e-5, atol=1e-6)
        # The API returns the data's unit: λ[cm⁻²] = λ[m⁻²] · (0.01 m/cm)² = 1e-4 · λ[m⁻²].
        assert np.allclose(model.latent_to_spectrum(zt).numpy(), 1e-4 * rho_m2, rtol=1e-5,
                           atol=1e-10)  # fmt: skip
        assert np.allclose(model.spectrum_from_shape(x).numpy(), 1e-4 * rho_m2, rtol=1e-5,
                           atol=1e-10)  # fmt: skip


def _yaml(path: str) -> dict:
    return OmegaConf.to_container(OmegaConf.load(Path(CONF) / "model" / path))


@pytest.mark.parametrize(
    "cls, path",
    [
        (SpectralAutoencoder, "mesh_mlp.yaml"),
        (SpectralMLP, "spectral_map/mlp.yaml"),
        (MeshEncoder, "encoder/mlp.yaml"),
        (MeshDecoder, "decoder/mlp.yaml"),
        (PointNetEncoder, "encoder/pointnet.yaml"),
    ],
)
def test_python_defaults_equal_yaml_defaults(cls, path):
    yaml = _yaml(path)
    checked = 0
    for name, param in inspect.signature(cls).parameters.items():
        if param.default is inspect.Parameter.empty or name not in yaml:
            continue
        value = yaml[name]
        if isinstance(value, dict) or (isinstance(value, str) and value[:2] in ("${", "??")):
            continue  # a sub-network config, or interpolated from the model config
        default = list(param.default) if isinstance(param.default, tuple) else param.default
        assert value == default, f"{cls.__name__}.{name}: Python {default!r}, YAML {value!r}"
        checked += 1
    assert checked >= 1
