"""COMA: raw PLY layout, eyeball removal, the authors' MATLAB v7.3 files (both axis orders)."""

from pathlib import Path

import h5py
import hdf5storage
import numpy as np
import pytest
import scipy.io
import trimesh

from spec2shape.data.datamodules import SpectralDataModule
from spec2shape.data.store import open_dataset
from spec2shape.geometry.io import save_mesh
from spec2shape.sources import coma
from spec2shape.sources.common import PrepOptions

ROOT = Path(__file__).resolve().parents[1]

# The release importer keeps the released eigenvalues (K=None); no progress bars in tests.
MAT_QUIET = PrepOptions(K=None, progress=False)


def _head_and_eyes(seed=0):
    """A fake FLAME: head (42-vertex icosphere) + two 12-vertex 'eyeballs', vertex order
    shuffled so the eyeballs are interleaved with the head (re-indexing is exercised).

    Returns vertices (66, 3), faces, and the shuffled indices of the head vertices in their
    original head order.
    """
    head = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
    eye_l = trimesh.creation.icosphere(subdivisions=0, radius=0.15)
    eye_r = trimesh.creation.icosphere(subdivisions=0, radius=0.15)
    parts = [
        (np.asarray(head.vertices), np.asarray(head.faces)),
        (np.asarray(eye_l.vertices) + [0.4, 0.3, 0.8], np.asarray(eye_l.faces)),
        (np.asarray(eye_r.vertices) + [-0.4, 0.3, 0.8], np.asarray(eye_r.faces)),
    ]
    verts, faces, off = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + off)
        off += len(v)
    v, f = np.concatenate(verts), np.concatenate(faces)
    perm = np.random.default_rng(seed).permutation(len(v))  # new position of old vertex i
    v_new = np.empty_like(v)
    v_new[perm] = v
    return v_new, perm[f], perm[: len(head.vertices)]


def _write_raw(root, subjects=("s1", "s2", "s3"), expressions=("e1", "e2"), n_frames=12):
    v, f, head_idx = _head_and_eyes()
    for si, s in enumerate(subjects):
        for e in expressions:
            d = root / s / e
            d.mkdir(parents=True)
            for t in range(n_frames):
                scale = np.array([1.0 + 0.1 * si, 1.0 + 0.02 * t, 1.0])
                save_mesh(d / f"{e}.{t:06d}.ply", v * scale, f)
    return v, f, head_idx


def test_noeye_detects_eyeballs_and_reindexes():
    v, f, head_idx = _head_and_eyes()
    keep, faces = coma.noeye_vertices(f, len(v))
    np.testing.assert_array_equal(keep, np.sort(head_idx))
    assert faces.shape == (80, 3) and faces.max() == 41
    # Same triangles as the original head, expressed through the kept vertex positions.
    head = trimesh.creation.icosphere(subdivisions=1)
    got = {tuple(sorted(map(tuple, np.round(v[keep][t], 9)))) for t in faces}
    want = {tuple(sorted(map(tuple, np.round(head.vertices[t], 9)))) for t in head.faces}
    assert got == want


def test_noeye_index_file_equivalent(tmp_path):
    v, f, head_idx = _head_and_eyes()
    eyes = np.setdiff1d(np.arange(len(v)), head_idx)
    (tmp_path / "eyes.txt").write_text(" ".join(map(str, eyes)))
    keep, faces = coma.noeye_vertices(f, len(v), coma.load_index_file(tmp_path / "eyes.txt"))
    keep2, faces2 = coma.noeye_vertices(f, len(v))
    np.testing.assert_array_equal(keep, keep2)
    np.testing.assert_array_equal(faces, faces2)
    with pytest.raises(ValueError, match="0-based"):
        coma.noeye_vertices(f, len(v), np.array([len(v)]))


def _strip(start, count):
    """Triangle strip over vertices start..start+count-1 (one connected component)."""
    i = np.arange(start, start + count - 2)
    return np.stack([i, i + 1, i + 2], axis=1)


def test_noeye_flame_vertex_count_is_checked():
    n = coma.FLAME_N_VERTICES
    head = coma.FLAME_NOEYE_N_VERTICES
    eye = (n - head) // 2
    faces = np.concatenate([_strip(0, head), _strip(head, eye), _strip(head + eye, eye)])
    keep, out = coma.noeye_vertices(faces, n)
    assert keep.size == 3931 and out.max() == 3930
    # A 5,023-vertex mesh that is not FLAME (one component) is refused.
    with pytest.raises(ValueError, match="3931"):
        coma.noeye_vertices(_strip(0, n), n)


def test_scan_and_subsample(tmp_path):
    _write_raw(tmp_path, subjects=("s1",), expressions=("e1", "e2"), n_frames=21)
    (tmp_path / "s1" / "e1" / "notes.ply").write_text("x")  # wrong name: skipped
    frames = coma.scan_coma(tmp_path)
    assert len(frames) == 42
    sub = coma.subsample_sequences(frames, 10)
    assert [(fr.expression, fr.frame) for fr in sub] == [
        ("e1", 0),
        ("e1", 10),
        ("e1", 20),
        ("e2", 0),
        ("e2", 10),
        ("e2", 20),
    ]


def test_missing_raw_data_names_layout(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"<subject>/<expression>/<expression>\.<frame>"):
        coma.scan_coma(tmp_path / "nope")
    with pytest.raises(FileNotFoundError, match="coma.is.tue.mpg.de"):
        coma.scan_coma(tmp_path)
    with pytest.raises(FileNotFoundError, match=r"coma_FEM\.mat.*noeye_evals_FEM3"):
        coma.import_coma_mat(tmp_path, tmp_path / "x.h5", options=MAT_QUIET)


def test_prepare_coma_end_to_end(tmp_path):
    raw = tmp_path / "raw"
    v, f, head_idx = _write_raw(raw)
    out = coma.prepare_coma(
        raw,
        tmp_path / "coma.h5",
        val_fraction=0.25,
        variant_targets=(20,),
        n_variant_shapes=2,
        options=PrepOptions(K=5, seed=3, progress=False),
    )
    with open_dataset(out) as ds:
        split = {name: ds.split_indices(name) for name in ds.split_names}
        subj = ds.labels["subject"]
        # Train: frames 0 and 10 of 2 subjects x 2 expressions; test: all 24 frames of s3.
        assert len(split["train"]) == 8 and len(split["test"]) == 24 and len(split["val"]) == 2
        assert set(subj[split["test"]]) == {"s3"} and "s3" not in set(subj[split["train"]])
        assert set(ds.labels["frame"][split["train"]]) == {0, 10}
        assert not set(ds.labels["frame"][split["val"]]) & {0, 10}
        # Stored vertices = the file's head vertices in their original relative order.
        row = int(split["train"][-1])
        s, e, t = subj[row], ds.labels["expression"][row], int(ds.labels["frame"][row])
        mesh = trimesh.load(raw / s / e / f"{e}.{t:06d}.ply", process=False)
        np.testing.assert_allclose(
            ds.vertices(row), np.asarray(mesh.vertices)[np.sort(head_idx)], rtol=1e-6
        )
        assert ds.faces().shape == (80, 3)
        ev = ds.evals
        assert ev.shape == (34, 5) and np.all(np.diff(ev, axis=1) >= 0) and ev.min() > 0
        assert ds.point_index.shape == (8,)  # 20% of 42
        var = ds.variant("res20")
        assert len(var.vertices) == 2 and abs(len(var.vertices[0]) - 20) <= 1
        np.testing.assert_array_equal(var.source_index, split["test"][:2])
        assert np.isfinite(var.evals).all()


# ---------------------------------------------------------------------------- .mat files


def _fake_release(n_shapes=40, seed=0):
    """Noeye meshes of the fake head in deformed copies, and λ0..λ6 tables."""
    v, f, head_idx = _head_and_eyes()
    keep = np.sort(head_idx)
    rng = np.random.default_rng(seed)
    scales = 1 + 0.1 * rng.random((n_shapes, 1, 3))
    meshes = v[keep][None] * scales
    lam = np.sort(rng.uniform(1, 10, (n_shapes, 6)), axis=1)
    evals = np.concatenate([rng.uniform(-1e-12, 1e-12, (n_shapes, 1)), lam], axis=1)
    return v, f, meshes, evals


def _write_mat(path, variables, layout):
    if layout == "matlab":  # MATLAB-compatible v7.3: axes reversed on disk, MATLAB_class set
        hdf5storage.savemat(str(path), variables, format="7.3", matlab_compatible=True)
    elif layout == "c_order":  # plain h5py, arrays as in numpy
        with h5py.File(path, "w") as fh:
            for k, val in variables.items():
                fh.create_dataset(k, data=val)
    else:  # MATLAB v5 (not HDF5), read through scipy
        scipy.io.savemat(path, variables)


@pytest.mark.parametrize("layout", ["matlab", "c_order", "v5"])
def test_coma_fem_mat_orientations(tmp_path, layout):
    _, _, meshes, evals = _fake_release()
    _write_mat(
        tmp_path / "coma_FEM.mat", {"meshes_noeye": meshes, "noeye_evals_FEM3": evals}, layout
    )
    if layout == "matlab":
        with h5py.File(tmp_path / "coma_FEM.mat") as fh:
            assert fh["meshes_noeye"].shape == (3, 42, 40)  # reversed on disk
    got_m, got_e, faces = coma.load_coma_fem_mat(tmp_path / "coma_FEM.mat")
    np.testing.assert_allclose(got_m, meshes, rtol=1e-6)
    np.testing.assert_array_equal(got_e, evals[:, 1:])
    assert faces is None


def test_lambda0_column_is_checked(tmp_path):
    _, _, meshes, evals = _fake_release()
    _write_mat(
        tmp_path / "coma_FEM.mat",
        {"meshes_noeye": meshes, "noeye_evals_FEM3": evals[:, 1:]},
        "matlab",
    )
    with pytest.raises(ValueError, match="λ0"):
        coma.load_coma_fem_mat(tmp_path / "coma_FEM.mat")


def test_point_index_mat(tmp_path):
    _write_mat(tmp_path / "PI_coma.mat", {"PI": np.array([[1.0, 5.0, 42.0]])}, "matlab")
    np.testing.assert_array_equal(
        coma.load_point_index_mat(tmp_path / "PI_coma.mat", 42), [0, 4, 41]
    )
    with pytest.raises(ValueError, match=r"\[1, 41\]"):
        coma.load_point_index_mat(tmp_path / "PI_coma.mat", 41)


def test_remeshed_mat_with_cell_meshes(tmp_path):
    rng = np.random.default_rng(1)
    lam = np.sort(rng.uniform(1, 5, (2, 4)), axis=1)
    evals = np.concatenate([np.zeros((2, 1)), lam], axis=1)
    shapes = [trimesh.creation.icosphere(subdivisions=s) for s in (0, 1)]
    verts = np.empty(2, dtype=object)
    tris = np.empty(2, dtype=object)
    for i, m in enumerate(shapes):
        verts[i] = np.asarray(m.vertices)
        tris[i] = np.asarray(m.faces, dtype=np.float64) + 1  # MATLAB: 1-based doubles
    _write_mat(
        tmp_path / "r.mat", {"all_evals_FEM3": evals, "meshes": verts, "faces": tris}, "matlab"
    )
    rem = coma.load_remeshed_mat(tmp_path / "r.mat", n_rows_max=10)
    np.testing.assert_array_equal(rem["evals"], lam)
    for m, v, f in zip(shapes, rem["vertices"], rem["faces"], strict=True):
        np.testing.assert_allclose(v, m.vertices, rtol=1e-6)
        np.testing.assert_array_equal(f, m.faces)


def test_import_coma_mat_end_to_end(tmp_path):
    v, f, meshes, evals = _fake_release()
    mat = tmp_path / "mat"
    mat.mkdir()
    _write_mat(mat / "coma_FEM.mat", {"meshes_noeye": meshes, "noeye_evals_FEM3": evals}, "matlab")
    rem_evals = np.concatenate(
        [np.zeros((3, 1)), np.sort(np.random.default_rng(2).random((3, 6)) + 1, 1)], 1
    )
    _write_mat(mat / "remeshed_200.mat", {"all_evals_FEM3": rem_evals}, "matlab")
    _write_mat(mat / "PI_coma.mat", {"PI": np.array([[2.0, 3.0, 7.0]])}, "matlab")
    save_mesh(tmp_path / "template.ply", v, f)  # with eyeballs: removed on import
    protocol = {
        "test_start_row": 31,
        "outlier_rows": (5, 33),
        "remeshed_rows": (11,),
        "datastep": 10,
    }
    out = coma.import_coma_mat(
        mat,
        tmp_path / "coma.h5",
        faces_from=tmp_path / "template.ply",
        protocol=protocol,
        val_fraction=0.5,
        options=MAT_QUIET,
    )
    with open_dataset(out) as ds:
        rows = ds.labels["mat_row"]
        # 1-based rows: train = 1, 21 (11 reserved, 31+ test); test = 31..40 without 33.
        np.testing.assert_array_equal(rows[ds.split_indices("train")], [1, 21])
        np.testing.assert_array_equal(rows[ds.split_indices("test")], [31, 32, *range(34, 41)])
        val_rows = rows[ds.split_indices("val")]
        assert len(val_rows) == 1 and val_rows[0] not in (1, 5, 11, 21) and val_rows[0] < 31
        np.testing.assert_array_equal(ds.evals, evals[rows - 1, 1:])
        np.testing.assert_allclose(ds.vertices(0), meshes[rows[0] - 1], rtol=1e-6)
        np.testing.assert_array_equal(ds.point_index, [1, 2, 6])
        var = ds.variant("res200")
        np.testing.assert_array_equal(rows[var.source_index], [31, 32, 34])
        np.testing.assert_array_equal(var.evals, rem_evals[:, 1:])
    # The DataModule serves it: point clouds = the PI vertices, evals-only variant exposed.
    dm = SpectralDataModule(out, k=6, mode="points", batch_size=2)
    dm.setup()
    batch = next(iter(dm.test_dataloader()))
    assert batch["points"].shape == (2, 3, 3) and batch["evals"].shape == (2, 6)
    np.testing.assert_allclose(batch["points"][0].numpy(), meshes[30][[1, 2, 6]], rtol=1e-6)
    assert dm.variants["res200"].evals.shape == (3, 6)


def test_import_rejects_mismatched_faces(tmp_path):
    v, f, meshes, evals = _fake_release()
    mat = tmp_path / "mat"
    mat.mkdir()
    _write_mat(mat / "coma_FEM.mat", {"meshes_noeye": meshes, "noeye_evals_FEM3": evals}, "matlab")
    with pytest.raises(ValueError, match="faces_from"):
        coma.import_coma_mat(mat, tmp_path / "a.h5", options=MAT_QUIET)
    head = trimesh.creation.icosphere(subdivisions=1)
    scrambled = np.random.default_rng(5).permutation(42)[np.asarray(head.faces)]
    save_mesh(tmp_path / "bad.ply", np.asarray(head.vertices), scrambled)
    with pytest.raises(ValueError, match="vertex order"):
        coma.import_coma_mat(
            mat, tmp_path / "a.h5", faces_from=tmp_path / "bad.ply", options=MAT_QUIET
        )
