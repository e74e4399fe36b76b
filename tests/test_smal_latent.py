"""The SMAL parametric latent: torch skinning, the stored model, the SMAL encoder/decoder."""

from __future__ import annotations

import csv

import h5py
import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from helpers.datasets import train_cfg
from helpers.smal import toy_model_arrays, write_families, write_model
from spec2shape.data.datamodules import SpectralDataModule
from spec2shape.data.smal_model import GROUP, has_smal_model, read_smal_model
from spec2shape.geometry import smal as body
from spec2shape.geometry.skinning import blend_skinning
from spec2shape.models.components import SMALDecoder, SMALEncoder
from spec2shape.runs import open_run
from spec2shape.sources import smal
from spec2shape.sources.common import PrepOptions
from spec2shape.training import train

N_SHAPES = 20
OPTIONS = PrepOptions(K=4, seed=1, progress=False)


def _toy_torch(seed=0):
    """The 3-joint toy model of test_smal as float64 tensors, plus its vertex parts."""
    arrays, part = toy_model_arrays(seed)
    t = {k: torch.as_tensor(np.asarray(arrays[k], dtype=np.float64)) for k in
         ("v_template", "shapedirs", "posedirs", "weights")}  # fmt: skip
    t["J_regressor"] = torch.as_tensor(arrays["J_regressor"].toarray())
    return t, [-1, 0, 1], part


def _skin(t, parents, betas, pose, posedirs=True):
    return blend_skinning(
        t["v_template"], t["shapedirs"], t["posedirs"] if posedirs else None,
        t["J_regressor"], t["weights"], parents, betas, pose,
    )  # fmt: skip


def _homogeneous_reference(t, parents, betas, pose):
    """Textbook LBS with 4×4 homogeneous matrices, one shape (independent formulation)."""
    v = t["v_template"].numpy() + t["shapedirs"].numpy() @ betas
    joints = t["J_regressor"].numpy() @ v
    R = Rotation.from_rotvec(pose).as_matrix()
    v = v + t["posedirs"].numpy() @ (R[1:] - np.eye(3)).ravel()
    G = []
    for j, p in enumerate(parents):  # parents precede children in the toy chain
        local = np.eye(4)
        local[:3, :3], local[:3, 3] = R[j], joints[j] - (joints[p] if p >= 0 else 0)
        G.append(G[p] @ local if p >= 0 else local)
    rest = [np.block([[np.eye(3), -joints[j][:, None]], [np.zeros((1, 3)), 1]]) for j in range(3)]
    A = np.stack([G[j] @ rest[j] for j in range(3)])
    T = np.einsum("nj,jab->nab", t["weights"].numpy(), A)
    return np.einsum("nab,nb->na", T, np.hstack([v, np.ones((len(v), 1))]))[:, :3]


def test_skinning_hand_cases():
    t, parents, part = _toy_torch()
    v = t["v_template"]
    zero_pose = torch.zeros(1, 3, 3, dtype=torch.float64)
    torch.testing.assert_close(_skin(t, parents, torch.zeros(1, 4).double(), zero_pose)[0], v)
    betas = torch.tensor([[0.3, -1.2, 0.0, 2.0]], dtype=torch.float64)
    expected = v + torch.einsum("ncb,b->nc", t["shapedirs"], betas[0])
    torch.testing.assert_close(_skin(t, parents, betas, zero_pose)[0], expected, rtol=0, atol=1e-14)
    # Root about z by 0.7 rad: every vertex turns about the root joint (root drives no
    # pose correctives, so the posedirs model gives the same).
    pose = zero_pose.clone()
    pose[0, 0, 2] = 0.7
    c, s = np.cos(0.7), np.sin(0.7)
    Rz = torch.tensor([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=torch.float64)
    j0 = t["J_regressor"][0] @ v
    torch.testing.assert_close(_skin(t, parents, torch.zeros(1, 0).double(), pose)[0],
                               j0 + (v - j0) @ Rz.T, rtol=0, atol=1e-13)  # fmt: skip


def test_two_bone_chain_with_blended_weights():
    # Bone 0 at the origin, bone 1 at (1, 0, 0); a vertex at (2, 0, 0) on bone 1 and one at
    # (1.5, 0, 0) half on each; joint 1 turns 90° about z.
    v = torch.tensor([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [1.5, 0, 0]], dtype=torch.float64)
    weights = torch.tensor([[1.0, 0], [0, 1], [0, 1], [0.5, 0.5]], dtype=torch.float64)
    reg = torch.tensor([[1.0, 0, 0, 0], [0, 1, 0, 0]], dtype=torch.float64)
    pose = torch.tensor([[[0, 0, 0], [0, 0, np.pi / 2]]], dtype=torch.float64)
    out = blend_skinning(v, torch.zeros(4, 3, 0, dtype=torch.float64), None, reg, weights,
                         [-1, 0], torch.zeros(1, 0, dtype=torch.float64), pose)[0]  # fmt: skip
    # (2,0,0) → J1 + Rz90 (1,0,0) = (1,1,0); (1.5,0,0) → ½ (1.5,0,0) + ½ (1, 0.5, 0).
    expected = torch.tensor([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [1.25, 0.25, 0]])
    torch.testing.assert_close(out, expected.double(), rtol=0, atol=1e-15)


def test_skinning_matches_a_homogeneous_reference_batched():
    t, parents, _ = _toy_torch()
    rng = np.random.default_rng(3)
    betas, pose = rng.normal(size=(5, 4)), rng.normal(0, 0.6, size=(5, 3, 3))
    out = _skin(t, parents, torch.as_tensor(betas), torch.as_tensor(pose)).numpy()
    for i in range(5):
        np.testing.assert_allclose(out[i], _homogeneous_reference(t, parents, betas[i], pose[i]),
                                   rtol=0, atol=1e-12)  # fmt: skip
    # The numpy entry point of dataset generation is the same computation.
    model = body.SMALModel(**{k: t[k].numpy() for k in ("v_template", "shapedirs", "posedirs",
                              "J_regressor", "weights")}, faces=np.zeros((0, 3), int),
                           parents=np.array(parents))  # fmt: skip
    np.testing.assert_allclose(body.lbs(model, betas[2], pose[2]), out[2], rtol=0, atol=1e-14)


def test_skinning_gradcheck_including_the_rest_pose():
    t, parents, _ = _toy_torch()
    small = {k: v[::6].contiguous() for k, v in t.items() if k != "J_regressor"}
    small["J_regressor"] = t["J_regressor"][:, ::6] * 6
    for pose in (
        torch.zeros(2, 3, 3),
        torch.randn(2, 3, 3, generator=torch.Generator().manual_seed(0)),
    ):
        betas = torch.randn(2, 4, dtype=torch.float64, requires_grad=True)
        pose = pose.double().requires_grad_(True)
        assert torch.autograd.gradcheck(lambda b, p: _skin(small, parents, b, p), (betas, pose))


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("smal_latent")
    write_model(tmp / "smal_CVPR2017.pkl", toy_model_arrays()[0])
    write_families(tmp / "smal_CVPR2017_data.pkl")
    files = (tmp / "smal_CVPR2017.pkl", tmp / "smal_CVPR2017_data.pkl", tmp / "smal.h5")
    out = smal.prepare_smal(*files, n_shapes=N_SHAPES, options=OPTIONS)
    with h5py.File(out) as f:
        x = torch.as_tensor(f["vertices"][()])
        codes = np.hstack([f["factors/betas"][()], f["factors/pose"][()].reshape(N_SHAPES, -1)])
    return out, x, torch.as_tensor(codes, dtype=torch.float32)


def _fitted_pair(path, normalization: str = "global"):
    """Decoder/encoder fitted as SpectralAutoencoder.setup does, with a data normalisation."""
    dm = SpectralDataModule(path, k=4)
    dm.setup()
    x = torch.as_tensor(dm.train_shapes(), dtype=torch.float64)
    offset = x.mean(0) if normalization == "vertex" else x.mean((0, 1))[None]
    scale = (x - offset).pow(2).mean().sqrt()
    decoder, encoder = SMALDecoder(42, 3, 13), SMALEncoder(42, 3, 13)
    encoder.attach_decoder(decoder)
    decoder.fit_to_data(dm, offset.float(), scale.float(), encoder=encoder)
    return decoder, encoder, offset.float(), scale.float()


@pytest.mark.parametrize("normalization", ["global", "vertex"])
def test_decoder_reproduces_prepared_shapes_from_their_factors(prepared, normalization):
    path, x, codes = prepared
    decoder, encoder, offset, scale = _fitted_pair(path, normalization)
    torch.testing.assert_close(offset + scale * decoder(codes), x, rtol=0, atol=2e-6)
    assert not list(decoder.parameters()) and not list(encoder.parameters())
    # Prepared rows get their stored parameters, exactly.
    xn = (x - offset) / scale
    torch.testing.assert_close(encoder(xn, rows=torch.arange(N_SHAPES)), codes, rtol=0, atol=0)


def test_encoder_fits_shapes_without_stored_parameters(prepared):
    path, x, codes = prepared
    decoder, encoder, offset, scale = _fitted_pair(path)
    xn = (x - offset) / scale
    # No rows, or rows whose stored parameters are another shape's: the LM fit from 0.
    for z in (encoder(xn[:4]), encoder(xn[:4], rows=torch.tensor([5, 6, 7, 8]))):
        torch.testing.assert_close(z, codes[:4], rtol=0, atol=2e-5)
    assert float(codes[:4].abs().min()) < 1 and float(codes[:4, 4:].abs().max()) > 0.1
    # A shape outside the prepared set (a larger root and joint rotation).
    truth = codes[:1].clone()
    truth[0, 4:] = torch.tensor([0.2, -0.3, 0.5, 0.6, 0.1, -0.4, 0.0, 0.5, 0.3])
    torch.testing.assert_close(encoder(decoder(truth)), truth, rtol=0, atol=2e-5)
    assert SMALEncoder(42, 3, 13, fit_steps=0).fit_steps == 0  # fit_steps=0 allowed (z = 0)


def test_resume_adds_the_model_and_a_wrong_model_is_refused(prepared, tmp_path):
    path, x, codes = prepared
    old = tmp_path / "old.h5"
    old.write_bytes(path.read_bytes())
    with h5py.File(old, "r+") as f:
        del f[GROUP]
    with pytest.raises(ValueError, match=r"old.h5.*'smal_model/v_template'.*data_prep/smal\.py"):
        _fitted_pair(old)
    model_file = path.parent / "smal_CVPR2017.pkl"
    data_file = path.parent / "smal_CVPR2017_data.pkl"
    smal.prepare_smal(model_file, data_file, old, n_shapes=N_SHAPES, options=OPTIONS)
    assert has_smal_model(old)
    np.testing.assert_array_equal(read_smal_model(old).betas, read_smal_model(path).betas)
    other = tmp_path / "other.pkl"
    write_model(other, toy_model_arrays(seed=5)[0])  # other shape directions
    with h5py.File(old, "r+") as f:
        del f[GROUP]
    with pytest.raises(
        ValueError, match=r"old.h5: the SMAL model from .*other.pkl does not reproduce"
    ):
        smal.prepare_smal(other, data_file, old, n_shapes=N_SHAPES, options=OPTIONS)


def test_size_and_attachment_errors(prepared):
    path, _, _ = prepared
    dm = SpectralDataModule(path, k=4)
    dm.setup()
    with pytest.raises(ValueError, match=r"13 parameters \(4 betas \+ 3 x 3.*latent_dim=null"):
        SMALDecoder(42, 3, 12).fit_to_data(dm, torch.zeros(1, 3), torch.ones(()))
    with pytest.raises(RuntimeError, match="no SMAL model yet"):
        SMALDecoder(42, 3, 13)(torch.zeros(1, 13))
    with pytest.raises(RuntimeError, match="attach_decoder"):
        SMALEncoder(42, 3, 13)(torch.zeros(1, 42, 3))


@pytest.mark.slow
def test_pi_trains_on_the_smal_latent_and_the_checkpoint_is_self_contained(prepared, tmp_path):
    path, x, codes = prepared
    cfg = train_cfg(tmp_path / "run", "experiment=smal_mesh", "model=smal_params",
                    f"data.path={path}", "trainer.max_epochs=3", "callbacks=model_checkpoint",
                    "test=false", "model.optimizer.lr=1e-2")  # fmt: skip
    train(cfg)
    assert cfg.model.latent_dim == 13  # 4 betas + 3 joints x 3, from the file
    with open(tmp_path / "run" / "csv" / "metrics.csv") as fh:
        rows = [r for r in csv.DictReader(fh) if r.get("train/pi")]
    pi = [float(r["train/pi"]) for r in rows]
    recon = [float(r["train/recon"]) for r in rows]
    assert len(pi) == 3 and np.isfinite(pi).all() and pi[-1] < pi[0]  # π learns the parameters
    # E gives the stored parameters: ℓ_X is float rounding only.
    assert max(recon) < 1e-9
    run = open_run(tmp_path / "run" / "checkpoints" / "last.ckpt")
    # Only π and ρ have weights to train: the optimiser holds exactly theirs.
    state = torch.load(tmp_path / "run" / "checkpoints" / "last.ckpt", weights_only=False)
    n_trained = len(list(run.model.pi.parameters())) + len(list(run.model.rho.parameters()))
    assert len(state["optimizer_states"][0]["state"]) == n_trained
    # The checkpoint alone decodes the stored parameters and encodes new meshes by fitting.
    run.model.eval()
    torch.testing.assert_close(run.model.decode(codes), x, rtol=0, atol=2e-6)
    torch.testing.assert_close(run.model.encode(x[:3]), codes[:3], rtol=0, atol=2e-5)
