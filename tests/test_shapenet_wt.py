"""ShapeNet watertight: class folders, artifact pruning, decimation, points, outlier pruning."""

import logging
from pathlib import Path

import numpy as np
import pytest
import trimesh

from spec2shape.data.datamodules import SpectralDataModule
from spec2shape.data.store import open_dataset, write_dataset
from spec2shape.geometry.io import save_mesh
from spec2shape.sources import shapenet_wt as sn
from spec2shape.sources.common import PrepOptions

ROOT = Path(__file__).resolve().parents[1]


def _two_boxes():
    a = trimesh.creation.box()
    b = trimesh.creation.box()
    b.apply_translation([3, 0, 0])
    return np.concatenate([a.vertices, b.vertices]), np.concatenate([a.faces, b.faces + 8])


def _open_sphere():
    s = trimesh.creation.icosphere(subdivisions=1)
    return np.asarray(s.vertices), np.asarray(s.faces)[1:]


def _write_tree(root):
    """airplane: 3 good meshes + 2 broken ones; chair: 3 good meshes (one nested)."""
    good = [
        trimesh.creation.icosphere(subdivisions=1),
        trimesh.creation.box(),
        trimesh.creation.capsule(height=1.0, radius=0.4, count=[8, 8]),
    ]
    for synset in ("02691156", "03001627"):
        (root / synset).mkdir(parents=True)
        for i, m in enumerate(good):
            m = m.copy()
            m.apply_scale(1.0 + 0.1 * i + (0.5 if synset == "03001627" else 0.0))
            save_mesh(root / synset / f"m{i}.obj", m.vertices, m.faces)
    (root / "03001627" / "nested").mkdir()
    (root / "03001627" / "m2.obj").rename(root / "03001627" / "nested" / "model.obj")
    save_mesh(root / "02691156" / "twoparts.obj", *_two_boxes())
    save_mesh(root / "02691156" / "holey.obj", *_open_sphere())


def test_resolve_classes():
    assert sn.resolve_classes(None) == [
        ("airplane", "02691156"),
        ("watercraft", "04530566"),
        ("display", "03211117"),
        ("chair", "03001627"),
    ]
    assert sn.resolve_classes(["boat", "03211117", "12345678"]) == [
        ("watercraft", "04530566"),
        ("display", "03211117"),
        ("12345678", "12345678"),
    ]
    with pytest.raises(ValueError, match="unknown ShapeNet class 'spaceship'"):
        sn.resolve_classes(["spaceship"])


def test_check_watertight_reasons():
    box = trimesh.creation.box()
    v, f = sn.check_watertight(box.vertices, box.faces)
    assert v.shape == (8, 3) and f.shape == (12, 3)
    with pytest.raises(ValueError, match="2 connected components"):
        sn.check_watertight(*_two_boxes())
    with pytest.raises(ValueError, match="3 boundary edges"):
        sn.check_watertight(*_open_sphere())
    fin = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    with pytest.raises(ValueError, match="non-manifold edges"):
        sn.check_watertight(fin, [[0, 1, 2], [0, 1, 3], [0, 1, 4]])
    flat = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], float)
    with pytest.raises(ValueError, match="degenerate"):
        sn.check_watertight(flat, [[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]])
    # Unreferenced vertices are dropped, not an error.
    v2, _ = sn.check_watertight(np.vstack([box.vertices, [[9, 9, 9]]]), box.faces)
    assert v2.shape == (8, 3)


def test_process_mesh_decimates_and_samples(tmp_path):
    s = trimesh.creation.icosphere(subdivisions=3)  # 642 vertices
    save_mesh(tmp_path / "s.obj", s.vertices, s.faces)
    v, f, p = sn.process_mesh(tmp_path / "s.obj", max_vertices=300, n_points=500, seed=1)
    assert 250 <= len(v) <= 300
    sn.check_watertight(v, f)
    # Points lie on the decimated surface, which stays close to the unit sphere.
    assert p.shape == (500, 3)
    _, dist, _ = trimesh.proximity.closest_point(trimesh.Trimesh(v, f, process=False), p)
    assert dist.max() < 1e-9
    assert np.abs(np.linalg.norm(p, axis=1) - 1).max() < 0.05
    _, _, p2 = sn.process_mesh(tmp_path / "s.obj", max_vertices=300, n_points=500, seed=1)
    np.testing.assert_array_equal(p, p2)


def test_prepare_prunes_with_logged_reasons(tmp_path, caplog):
    raw = tmp_path / "raw"
    _write_tree(raw)
    with caplog.at_level(logging.WARNING, logger="spec2shape.sources.shapenet_wt"):
        out = sn.prepare_shapenet_wt(
            raw,
            tmp_path / "sn.h5",
            classes=["airplane", "chair"],
            fractions=(0.34, 0.33, 0.33),
            n_points=50,
            outlier_threshold=None,
            options=PrepOptions(K=4, progress=False),
        )
    text = caplog.text
    assert "twoparts.obj: 2 connected components" in text
    assert "holey.obj" in text and "boundary edges" in text
    lines = (tmp_path / "sn.h5.pruned.tsv").read_text().splitlines()
    assert len(lines) == 2 and all("\t" in line for line in lines)
    assert not (tmp_path / "sn.h5.parts").exists()
    with open_dataset(out) as ds:
        assert ds.n_shapes == 6 and not ds.shared_faces
        assert sorted(ds.labels["model_id"].tolist()) == ["m0", "m0", "m1", "m1", "m2", "nested"]
        assert sorted(set(ds.labels["synset"])) == ["02691156", "03001627"]
        assert ds.points.shape == (6, 50, 3)
        box_rows = np.flatnonzero(ds.labels["model_id"] == "m1")
        assert all(len(ds.vertices(i)) == 8 for i in box_rows)
        for name in ("airplane", "chair"):  # one shape of each class per split
            rows = np.flatnonzero(ds.labels["class"] == name)
            assert sorted(int(np.isin(r, ds.split_indices("test"))) for r in rows) == [0, 0, 1]
        ev = ds.evals
        assert np.isfinite(ev).all() and (ev > 0).all()
    dm = SpectralDataModule(out, k=4, mode="points", batch_size=4)
    dm.setup()
    batch = next(iter(dm.train_dataloader()))
    assert batch["points"].shape == (2, 50, 3) and batch["evals"].shape == (2, 4)


def test_missing_data_names_layout(tmp_path):
    with pytest.raises(FileNotFoundError, match="Huang et al"):
        sn.prepare_shapenet_wt(
            tmp_path / "none", tmp_path / "x.h5", options=PrepOptions(progress=False)
        )
    (tmp_path / "r").mkdir()
    with pytest.raises(FileNotFoundError, match=r"02691156 \(airplane\) does not exist"):
        sn.find_shapenet_meshes(tmp_path / "r", sn.resolve_classes(["airplane"]))


def _spectra_file(path, evals, classes, split):
    box = trimesh.creation.box()
    n = len(evals)
    write_dataset(
        path,
        vertices=[box.vertices] * n,
        faces=[box.faces] * n,
        K=evals.shape[1],
        split=split,
        labels={"class": classes},
        evals=evals,
        evals_meta={"order": 3},
    )


def test_prune_spectral_outliers(tmp_path):
    rng = np.random.default_rng(0)
    base = np.array([2.0, 2.0, 2.0, 6.0, 6.0])
    n = 60
    evals = base * np.exp(rng.normal(0, 0.02, (n, 5)))
    classes = np.array(["a"] * 40 + ["b"] * 20)
    evals[40:] *= 10.0  # class b: a different (larger-eigenvalue) family, normal within it
    evals = np.sort(evals, axis=1)  # spectra are ascending (the reader refuses other rows)
    split = np.array(["train"] * n, dtype=object)
    split[[5, 45]] = "test"
    evals[3] *= [1, 1, 1, 1.5, 1.5]  # a training outlier of class a
    evals[5] *= 3.0  # a test outlier: kept
    _spectra_file(tmp_path / "d.h5", evals, classes, split.astype(str))
    pooled = sn.prune_spectral_outliers(tmp_path / "d.h5", group_by=None, dry_run=True)
    assert np.all(np.isin(np.arange(40, 60)[np.arange(40, 60) != 45], pooled))
    marked = sn.prune_spectral_outliers(tmp_path / "d.h5")
    np.testing.assert_array_equal(marked, [3])
    np.testing.assert_array_equal(sn.prune_spectral_outliers(tmp_path / "d.h5"), [3])
    with open_dataset(tmp_path / "d.h5") as ds:
        np.testing.assert_array_equal(ds.split_indices("excluded"), [3])
        np.testing.assert_array_equal(ds.split_indices("test"), [5, 45])
        assert len(ds.split_indices("train")) == 57
