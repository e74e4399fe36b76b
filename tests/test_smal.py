"""SMAL: chumpy-free model loading, Rodrigues / linear blend skinning, family sampling."""

import pickle
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from helpers.smal import FakeChumpy, toy_model_arrays, write_families, write_model
from spec2shape.data.datamodules import SpectralDataModule
from spec2shape.data.store import open_dataset
from spec2shape.geometry import smal as body
from spec2shape.sources import smal
from spec2shape.sources.common import PrepOptions

ROOT = Path(__file__).resolve().parents[1]
RZ90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


@pytest.fixture()
def model_file(tmp_path):
    arrays, part = toy_model_arrays()
    write_model(tmp_path / "smal_CVPR2017.pkl", arrays)
    return tmp_path / "smal_CVPR2017.pkl", arrays, part


def test_loads_without_chumpy(model_file):
    path, arrays, _ = model_file
    assert "chumpy" not in sys.modules
    with pytest.raises(ModuleNotFoundError):
        pickle.loads(path.read_bytes(), encoding="latin1")  # plain pickle needs chumpy
    model = body.load_smal_model(path)
    assert "chumpy" not in sys.modules
    np.testing.assert_array_equal(model.v_template, arrays["v_template"])
    np.testing.assert_array_equal(model.shapedirs, arrays["shapedirs"])
    np.testing.assert_array_equal(model.J_regressor, arrays["J_regressor"].toarray())
    np.testing.assert_array_equal(model.faces, arrays["f"].astype(np.int64))
    np.testing.assert_array_equal(model.parents, [-1, 0, 1])


def test_derived_chumpy_object_is_reported(tmp_path):
    arrays, _ = toy_model_arrays()
    with FakeChumpy() as ch:
        arrays["v_template"] = ch.Select(np.zeros(3))
        (tmp_path / "m.pkl").write_bytes(pickle.dumps(arrays, protocol=2))
    with pytest.raises(ValueError, match=r"v_template.*chumpy\.ch\.Select"):
        body.load_smal_model(tmp_path / "m.pkl")


def test_missing_files_name_the_source(tmp_path):
    with pytest.raises(FileNotFoundError, match="smal.is.tue.mpg.de"):
        body.load_smal_model(tmp_path / "smal_CVPR2017.pkl")
    (tmp_path / "x.pkl").write_bytes(pickle.dumps({"v_template": np.zeros((3, 3))}))
    with pytest.raises(ValueError, match="missing"):
        body.load_smal_model(tmp_path / "x.pkl")


def test_rodrigues_matches_scipy():
    rng = np.random.default_rng(0)
    r = np.concatenate([rng.normal(size=(50, 3)), [[0, 0, 0], [1e-9, 0, 0], [0, 0, np.pi]]])
    np.testing.assert_allclose(body.rodrigues(r), Rotation.from_rotvec(r).as_matrix(), atol=1e-13)


def test_lbs_identity_pose_is_shape_space(model_file):
    path, arrays, _ = model_file
    model = body.load_smal_model(path)
    betas = np.array([0.5, -1.0, 2.0])  # fewer betas than shape directions
    expected = arrays["v_template"] + arrays["shapedirs"][:, :, :3] @ betas
    np.testing.assert_allclose(body.lbs(model, betas, np.zeros((3, 3))), expected, atol=1e-12)


def test_lbs_single_and_chained_rotations(model_file):
    path, arrays, part = model_file
    model = body.load_smal_model(path)
    no_pd = body.SMALModel(**{**model.__dict__, "posedirs": None})
    v = arrays["v_template"]
    J = np.stack([v[part == j].mean(0) for j in range(3)])
    # 90 degrees about z at joint 1: its vertices (and its child's) turn about J1.
    pose = np.zeros((3, 3))
    pose[1] = [0, 0, np.pi / 2]
    out = body.lbs(no_pd, np.zeros(0), pose)
    i1 = np.flatnonzero(part == 1)[0]
    d = v[i1] - J[1]
    np.testing.assert_allclose(out[i1], J[1] + [-d[1], d[0], d[2]], atol=1e-12)
    i2 = np.flatnonzero(part == 2)
    np.testing.assert_allclose(out[i2], J[1] + (v[i2] - J[1]) @ RZ90.T, atol=1e-12)
    np.testing.assert_allclose(out[part == 0], v[part == 0], atol=1e-12)  # root untouched
    # Chain: joint 2 also turns by 90 degrees: its vertices turn by 180 about J2, carried
    # by joint 1: x = J1 + Rz90 (J2 - J1) + Rz180 (v - J2).
    pose[2] = [0, 0, np.pi / 2]
    out = body.lbs(no_pd, np.zeros(0), pose)
    rz180 = np.diag([-1.0, -1.0, 1.0])
    expected = J[1] + RZ90 @ (J[2] - J[1]) + (v[i2] - J[2]) @ rz180.T
    np.testing.assert_allclose(out[i2], expected, atol=1e-12)
    # Pose blend shapes: root-weighted vertices move by posedirs . vec(R_j - I).
    pose[2] = 0
    out_pd = body.lbs(model, np.zeros(0), pose)
    feature = np.concatenate([(RZ90 - np.eye(3)).ravel(), np.zeros(9)])
    i0 = part == 0
    np.testing.assert_allclose(out_pd[i0], v[i0] + arrays["posedirs"][i0] @ feature, atol=1e-12)


def test_family_sampling_statistics(tmp_path):
    means, covs = write_families(tmp_path / "d.pkl")
    m, c = body.load_smal_families(tmp_path / "d.pkl")
    np.testing.assert_array_equal(m, means)
    rng = np.random.default_rng(0)
    for scale in (1.0, 4.0):
        draws = smal.sample_betas(m[1], c[1], 40000, rng, scale=scale)
        np.testing.assert_allclose(draws.mean(0), means[1], atol=0.03 * np.sqrt(scale))
        np.testing.assert_allclose(
            np.cov(draws.T), scale * covs[1], atol=0.03 * scale * np.abs(covs[1]).max()
        )


def test_poses_are_bounded_with_fixed_root():
    pose = smal.sample_poses(5, 200, np.random.default_rng(1), max_angle=0.4)
    angles = np.linalg.norm(pose, axis=-1)
    assert np.all(angles[:, 0] == 0) and angles[:, 1:].max() <= 0.4
    assert angles[:, 1:].max() > 0.38 and abs(angles[:, 1:].mean() - 0.2) < 0.01


def test_generate_families_splits_and_test_variance(model_file, tmp_path):
    path, _, _ = model_file
    model = body.load_smal_model(path)
    means, covs = write_families(tmp_path / "d.pkl")
    options = dict(
        n_shapes=801, test_cov_scale=9.0, fractions=(0.5, 0.0, 0.5), seed=2, progress=False
    )
    gen = smal.generate_smal(model, means, covs, **options)
    assert np.bincount(gen["family"]).tolist() == [401, 400]
    for f in range(2):
        rows = gen["family"] == f
        test, train = rows & (gen["split"] == "test"), rows & (gen["split"] == "train")
        assert abs(test.sum() - train.sum()) <= 1
        ratio = gen["betas"][test].std(0) / gen["betas"][train].std(0)
        assert np.all((ratio > 2.2) & (ratio < 3.9))  # sqrt(9) = 3
    again = smal.generate_smal(model, means, covs, **options)
    np.testing.assert_array_equal(gen["vertices"], again["vertices"])


def test_prepare_smal_end_to_end(model_file, tmp_path):
    path, _, _ = model_file
    write_families(tmp_path / "smal_CVPR2017_data.pkl")
    out = smal.prepare_smal(
        path,
        tmp_path / "smal_CVPR2017_data.pkl",
        tmp_path / "smal.h5",
        n_shapes=20,
        options=PrepOptions(K=4, seed=1, progress=False),
    )
    model = body.load_smal_model(path)
    with open_dataset(out) as ds:
        assert ds.n_shapes == 20 and ds.K == 4
        fam = ds.labels["family"]
        assert sorted(set(fam)) == ["family0", "family1"]
        betas, pose = ds.factors["betas"], ds.factors["pose"]
        for i in (0, 13):
            np.testing.assert_allclose(
                ds.vertices(i), body.lbs(model, betas[i], pose[i]), rtol=1e-6, atol=1e-6
            )
        ev = ds.evals
        assert np.isfinite(ev).all() and np.all(np.diff(ev, axis=1) >= 0)
        assert ds.points.shape == (20, 8, 3)
        assert set(ds.split_names) == {"train", "val", "test"}
    dm = SpectralDataModule(out, k=4, mode="mesh", batch_size=4)
    dm.setup()
    batch = next(iter(dm.train_dataloader()))
    assert batch["vertices"].shape == (4, 42, 3) and dm.faces.shape == (80, 3)
