"""Style transfer against exact ground truth: the ground truths from stored factors (a linear
model checked by hand, the synthetic generator checked against the stored shapes), the
refusal of a file without factors, the evaluation's baselines and win counts, and the
optimiser's stopping rule on a convex toy objective."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest
import torch

from spec2shape.apps.ground_truth import TUBES_GENERATOR, factor_model
from spec2shape.apps.style_eval import draw_triples, evaluate_style_transfer
from spec2shape.apps.style_transfer import stop_reason, style_transfer
from spec2shape.data.linear_model import write_linear_model
from spec2shape.data.store import write_dataset
from spec2shape.errors import InputError
from spec2shape.models import SpectralAutoencoder
from spec2shape.runs.inputs import RunData
from spec2shape.sources.common import PrepOptions
from spec2shape.sources.synthetic.tubes import ARTICULATED, SyntheticConfig, generate_synthetic

MLP = "spec2shape.models.components.mlp."
K = 4


@pytest.fixture(scope="module")
def tubes(tmp_path_factory):
    cfg = SyntheticConfig(
        **{**ARTICULATED, "n_styles": 4, "poses_per_style": 3, "n_rings": 6, "n_around": 6},
        seed=3,
    )
    data = generate_synthetic(cfg)
    n = len(data["vertices"])
    evals = np.sort(np.random.default_rng(0).uniform(1, 10, (n, K)), axis=1)  # stand-ins
    split = np.array(["train"] * 6 + ["test"] * (n - 6))
    path = write_dataset(
        tmp_path_factory.mktemp("tubes") / "tubes.h5",
        vertices=data["vertices"],
        faces=data["faces"],
        K=K,
        split=split,
        labels=data["labels"],
        factors=data["factors"],
        evals=evals,
        attrs={"generator": TUBES_GENERATOR, "parameters": {**asdict(cfg), "K": K}},
    )
    return RunData.open(path, K)


# A linear model on a 4-vertex tetrahedron: x = m + a I + b E (one identity, one expression
# mode), rows (a, b) chosen so every ground truth is written down by hand below.
TETRA = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
FACES = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
I_MODE = np.array([[1.0, 0, 0]] * 4)  # identity: shift along x
E_MODE = np.array([[0.0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 2.0]])  # expression: raise vertex 3
AB = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, 0.0], [3.0, 1.0]])


@pytest.fixture
def linear_file(tmp_path):
    vertices = TETRA + AB[:, :1, None] * I_MODE + AB[:, 1:, None] * E_MODE
    path = write_dataset(
        tmp_path / "linear.h5",
        vertices=vertices,
        faces=FACES,
        K=K,
        split=["train", "train", "test", "test"],
        factors={"identity_weights": AB[:, :1], "expression_weights": AB[:, 1:]},
        evals=np.tile(np.arange(1.0, K + 1), (4, 1)),
    )
    write_linear_model(
        path, TETRA, np.stack([I_MODE, E_MODE]), ["identity_weights", "expression_weights"]
    )
    return RunData.open(path, K)


def test_linear_model_ground_truth_is_the_style_identity_in_the_pose_expression(linear_file):
    fm = factor_model(linear_file)
    assert fm.family == "linear_model"
    # Style row 2 (a = 2, b = 0) in the expression of pose row 3 (a = 3, b = 1): identity 2,
    # expression 1 → x = tetra + 2 along x everywhere, vertex 3 raised by 2.
    expected = np.array([[2.0, 0, 0], [3, 0, 0], [2, 1, 0], [2, 0, 3]])
    np.testing.assert_allclose(fm.shape(2, 3), expected, atol=1e-12)
    # and the reverse: identity 3, no expression.
    np.testing.assert_allclose(fm.shape(3, 2), TETRA + [3.0, 0, 0], atol=1e-12)
    # Signals: truth (2, 3) vs style row 2 differs at vertex 3 by 2 (mean over 4 vertices:
    # 4/4 = 1); vs pose row 3 by 1 along x everywhere (1).
    t = draw_triples(fm, 1, splits=["test"], seed=0, select="random")
    assert {tuple(sorted((int(t.style[0]), int(t.pose[0]))))} == {(2, 3)}
    np.testing.assert_allclose([t.pose_signal[0], t.style_signal[0]], [1.0, 1.0])
    np.testing.assert_allclose(fm.pose_magnitude([0, 1, 3]), [0.0, 0.5, 1.0])
    # Only two ordered pairs of the two test rows exist: both, each once.
    both = draw_triples(fm, 2, splits=["test"], seed=0, select="signal")
    assert sorted(zip(both.style.tolist(), both.pose.tolist(), strict=True)) == [(2, 3), (3, 2)]


def test_a_file_without_factors_is_refused_naming_what_is_missing(tmp_path):
    path = write_dataset(
        tmp_path / "plain.h5",
        vertices=np.stack([TETRA, TETRA * 1.1]),
        faces=FACES,
        K=K,
        split=["train", "test"],
        evals=np.tile(np.arange(1.0, K + 1), (2, 1)),
    )
    data = RunData.open(path, K)
    with pytest.raises(InputError) as err:
        factor_model(data)
    message = str(err.value)
    for needed in [
        str(path),
        "linear_model/",
        "factors/identity_weights",
        "smal_model/",
        "factors/betas",
        "data_prep/ict_facekit.py",
    ]:
        assert needed in message


def test_tubes_ground_truth_reproduces_the_stored_shapes(tubes):
    fm = factor_model(tubes)
    style = tubes.labels["style"]
    for s in range(len(style)):
        np.testing.assert_allclose(fm.shape(s, s), tubes.vertices[s], atol=1e-5)
    # Same style, other pose: the truth is the pose donor itself.
    s, p = 0, 2
    assert style[s] == style[p]
    np.testing.assert_allclose(fm.shape(s, p), tubes.vertices[p], atol=1e-5)
    # Another style in p's pose differs from both donors.
    q = int(np.flatnonzero(style != style[p])[0])
    truth = fm.shape(q, p)
    assert np.abs(truth - tubes.vertices[p]).max() > 1e-2
    assert np.abs(truth - tubes.vertices[q]).max() > 1e-2


def test_a_file_from_another_generator_version_is_refused(tubes):
    bent = RunData(
        tubes.path,
        tubes.vertices * 1.01,
        tubes.faces,
        tubes.evals,
        tubes.splits,
        tubes.labels,
        tubes.factors,
        attrs=tubes.attrs,
    )
    with pytest.raises(InputError, match="another version of its generator"):
        factor_model(bent)


def _tiny_model(n):
    mesh = {"n_vertices": n, "dim": 3, "latent_dim": 3}
    torch.manual_seed(0)
    return SpectralAutoencoder(
        encoder={"_target_": MLP + "MeshEncoder", **mesh, "hidden": [16]},
        decoder={"_target_": MLP + "MeshDecoder", **mesh, "hidden": [16]},
        pi={"_target_": MLP + "SpectralMLP", "in_features": K, "out_features": 3, "hidden": [8]},
        rho={"_target_": MLP + "SpectralMLP", "in_features": 3, "out_features": K, "hidden": [8]},
        k=K,
        latent_dim=3,
        n_vertices=n,
        shape_normalization="vertex",
    ).eval()


def test_evaluation_reports_baselines_and_win_counts(tubes):
    model = _tiny_model(tubes.vertices.shape[1])
    out = evaluate_style_transfer(model, tubes, n_pairs=3, seed=1, steps=3, fem=False)
    (s, p), per, summary = out["triples"].T, out["per_triple"], out["summary"]
    truth = np.stack([factor_model(tubes).shape(a, b) for a, b in zip(s, p, strict=True)])
    expected = ((tubes.vertices[p] - truth) ** 2).sum(-1).mean(-1)
    np.testing.assert_allclose(per["shape_error/pose_input"], expected, rtol=1e-6)
    np.testing.assert_allclose(per["signal/style"], expected, rtol=1e-6)
    np.testing.assert_allclose(
        per["signal/pose"], ((tubes.vertices[s] - truth) ** 2).sum(-1).mean(-1), rtol=1e-6
    )
    result = per["shape_error/result"]
    for name in ["pose_input", "pose_reconstruction", "shape_from_spectrum", "nn_baseline"]:
        assert summary["wins"][name] == int((result < per[f"shape_error/{name}"]).sum())
    assert summary["n_triples"] == 3 and summary["stop"] == {"max_steps": 3}
    assert np.all(per["shape_error/autoencoder_limit"] > 0)


def test_evaluation_with_fem_recomputes_the_spectra_of_result_and_truth(tubes):
    """fem=True: Σ|Δλ|/λ of the truth's and the result's own spectra (the dataset's FEM
    settings) to the style spectrum, as mesh_spectrum computes them."""
    from spec2shape.spectral import mesh_spectrum

    model = _tiny_model(tubes.vertices.shape[1])
    out = evaluate_style_transfer(model, tubes, n_pairs=2, seed=1, steps=2, fem=True)
    st = tubes.settings
    for i, s in enumerate(out["triples"][:, 0]):
        lam = tubes.evals[s, :K]
        for name, v in (("truth_fem", out["truth"][i]), ("result_fem", out["result"][i])):
            own = mesh_spectrum(v, tubes.faces, k=K, order=st.order, normalize=st.normalize)
            want = np.sum(np.abs(own - lam) / lam)
            np.testing.assert_allclose(
                out["per_triple"][f"spectral_distance/{name}"][i], want, rtol=1e-6
            )


# ------------------------------------------------------------------ the stopping rule
def test_stop_reason_on_a_hand_computed_sequence():
    # f_t = 1 + 2^-t: relative decrease over one step 0.25, 0.167, 0.1, 0.056 at t = 1..4;
    # with tol 0.1 the first value below it is at t = 4.
    f = [1 + 2.0**-t for t in range(6)]
    assert [stop_reason(f[: t + 1], 0.1, 1) for t in range(5)] == [None] * 4 + ["converged"]
    assert stop_reason([1.0, 1.0, 1.5], 0.1, 2) == "stalled"  # rose over the window
    assert stop_reason(f, None, 1) is None


class _Quadratic(torch.nn.Module):
    """ρ(v) = v, E = identity on (1, 2) 'shapes': Eq. 8 is the convex quadratic
    ‖λ − v‖² + w‖v − z0‖², minimised at (λ + w z0) / (1 + w)."""

    def __init__(self):
        super().__init__()
        self.rho = torch.nn.Identity()
        self.hparams = type("H", (), {"k": 2})()
        self.register_buffer("spectrum_std", torch.ones(2))

    def encode(self, x):
        return torch.as_tensor(x).reshape(len(x), -1)

    def latent_to_spectrum(self, v):
        return v

    def spectrum_to_latent(self, lam):  # π = identity: the style's code is λ itself
        return lam

    def decode(self, v):
        return v.reshape(len(v), 1, 2)


def _adam_history(lam, z0, w, lr, n):
    v = torch.tensor(z0, requires_grad=True)
    opt = torch.optim.Adam([v], lr=lr)
    lam = torch.as_tensor(lam)
    out = []
    for _ in range(n + 1):
        loss = ((lam - v) ** 2).sum() + w * ((v - torch.as_tensor(z0)) ** 2).sum()
        out.append((float(loss.detach()), v.detach().clone()))
        opt.zero_grad()
        loss.backward()
        opt.step()
    return out


def test_stopping_rule_stops_a_convex_objective_at_the_right_step():
    model, w, lr, tol, window = _Quadratic(), 1.0, 0.02, 1e-3, 10
    lam = np.array([[3.0, 1.0], [2.0, 3.0]], dtype=np.float32)
    z0 = np.array([[0.0, 0.0], [1.0, 1.0]], dtype=np.float32)
    out = style_transfer(model, lam, z0[:, None, :], w=w, lr=lr, steps=2000, tol=tol, window=window)
    for i in range(2):
        hist = _adam_history(lam[i], z0[i], w, lr, 2000)
        f = np.array([h[0] for h in hist])
        rel = (f[:-window] - f[window:]) / f[:-window]
        expected = window + int(np.flatnonzero(rel < tol)[0])
        assert out.steps[i] == expected and out.stop[i] == "converged"
        np.testing.assert_allclose(out.latent[i], hist[expected][1], atol=1e-6)
        np.testing.assert_allclose(out.final_objective[i], f[expected], rtol=1e-5)
        # converged: within 1 % of the analytic minimum's objective, w / (1 + w) ‖λ − z0‖²
        minimum = w / (1 + w) * ((lam[i] - z0[i]) ** 2).sum()
        assert out.final_objective[i] < 1.01 * minimum + 1e-3
    assert out.steps[0] != out.steps[1]  # pair by pair: the batch gives each pair alone
    alone = style_transfer(
        model, lam[1], z0[1][None], w=w, lr=lr, steps=2000, tol=tol, window=window
    )
    assert alone.steps == out.steps[1]
    np.testing.assert_allclose(alone.latent, out.latent[1], atol=1e-7)
    capped = style_transfer(
        model, lam[0], z0[0][None], w=w, lr=lr, steps=15, tol=tol, window=window
    )
    assert capped.steps == 15 and capped.stop == "max_steps"


def test_init_spectrum_starts_at_pi_of_the_style_and_reaches_the_same_minimum():
    model, w = _Quadratic(), 1.0
    lam = np.array([[3.0, 1.0]], dtype=np.float32)
    z0 = np.array([[0.0, 2.0]], dtype=np.float32)
    # No step: init=pose returns E(X_pose) = z0, init=spectrum returns π(λ) = λ.
    for init, start in [("pose", z0[0]), ("spectrum", lam[0])]:
        out = style_transfer(model, lam[0], z0, w=w, steps=0, init=init)
        np.testing.assert_allclose(out.latent, start)
        np.testing.assert_allclose(out.vertices, start[None])
        # start objective ‖λ − v‖² + w‖v − z0‖²: ‖λ − z0‖² = 9 + 1 at either end (w = 1)
        np.testing.assert_allclose(out.objective[0], 10.0)
    # Convex: both starts reach the analytic minimum (λ + w z0) / (1 + w) = (1.5, 1.5).
    for init in ("pose", "spectrum"):
        out = style_transfer(model, lam[0], z0, w=w, lr=0.01, steps=2000, tol=None, init=init)
        np.testing.assert_allclose(out.latent, [1.5, 1.5], atol=1e-3)
    # w = 3: the pose start is closer to the minimum (0.75, 1.75); a step of the spectrum
    # start moves away from λ, towards z0.
    one = style_transfer(model, lam[0], z0, w=3.0, lr=0.1, steps=1, init="spectrum")
    assert np.all(np.abs(one.latent - z0[0]) < np.abs(lam[0] - z0[0]))
    with pytest.raises(InputError, match="init must be one of"):
        style_transfer(model, lam[0], z0, init="style")


def test_smal_ground_truth_reposes_the_style_animal(tmp_path):
    from helpers.smal import toy_model_arrays, write_families, write_model
    from spec2shape.sources import smal

    write_model(tmp_path / "smal_CVPR2017.pkl", toy_model_arrays()[0])
    write_families(tmp_path / "smal_CVPR2017_data.pkl")
    path = smal.prepare_smal(
        tmp_path / "smal_CVPR2017.pkl",
        tmp_path / "smal_CVPR2017_data.pkl",
        tmp_path / "smal.h5",
        n_shapes=6,
        options=PrepOptions(K=K, seed=1, progress=False),
    )
    data = RunData.open(path, K)
    fm = factor_model(data)
    assert fm.family == "smal"
    for row in range(6):  # every stored animal is its own factors, re-posed
        np.testing.assert_allclose(fm.shape(row, row), data.vertices[row], atol=1e-5)
    truth = fm.shape(0, 1)  # animal 0's shape in animal 1's pose: neither donor
    assert np.abs(truth - data.vertices[0]).max() > 1e-3
    assert np.abs(truth - data.vertices[1]).max() > 1e-3
    assert fm.pose_magnitude([0])[0] > 0
