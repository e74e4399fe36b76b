"""ICT-FaceKit preparation on the real FaceXModel files (skipped when they are absent)."""

from __future__ import annotations

import gzip
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh

from spec2shape.data.store import open_dataset
from spec2shape.geometry.checks import check_manifold, connected_components
from spec2shape.sources.common import PrepOptions
from spec2shape.sources.ict_facekit import (
    ICTFaceConfig,
    find_obj,
    load_face_model,
    prepare_ict_face,
    sample_face_factors,
    sample_ood_factors,
    sample_sequence_factors,
)

RAW = Path(
    os.environ.get(
        "SPEC2SHAPE_ICT_DIR",
        Path(__file__).resolve().parents[2] / "shared" / "data" / "ict-facekit" / "FaceXModel",
    )
)
needs_raw = pytest.mark.skipif(
    not (RAW / "generic_neutral_mesh.obj.gz").is_file()
    and not (RAW / "generic_neutral_mesh.obj").is_file(),
    reason=f"ICT-FaceKit FaceXModel folder not found at {RAW} (set SPEC2SHAPE_ICT_DIR)",
)
EXPRESSIONS = ["jawOpen", "mouthSmile_L", "browInnerUp_L"]


def _read_v_lines(path: Path) -> np.ndarray:
    """The ``v`` records of an (optionally gzipped) OBJ, parsed independently of our loader."""
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as fh:
        rows = [line.split()[1:4] for line in fh if line.startswith("v ")]
    return np.asarray(rows, dtype=np.float64)


@pytest.fixture(scope="module")
def model():
    return load_face_model(RAW, "narrow", n_identity_modes=2, expressions=EXPRESSIONS)


@pytest.fixture(scope="module")
def small_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("ict") / "ict_small.h5"
    return prepare_ict_face(
        RAW,
        path,
        template_vertices=600,
        n_identities=10,
        expressions_per_identity=2,
        n_expression_types=4,
        n_identity_modes=3,
        expressions=EXPRESSIONS,
        resolutions=(300, 150),
        options=PrepOptions(K=10, workers=1, progress=False),
    )


@needs_raw
def test_narrow_region_topology_and_area(model):
    # README: the narrow face area is vertices [0:6705] and polygons [0:6559], all quads
    # there, so 2 x 6560 triangles.
    assert model.neutral.shape == (6706, 3)
    assert model.faces.shape == (13120, 3)
    check_manifold(model.faces)
    assert connected_components(model.faces, 6706)[0] == 1
    mesh = trimesh.Trimesh(model.neutral, model.faces, process=False)
    assert mesh.is_winding_consistent
    tri_area = mesh.area_faces
    assert (tri_area > 0).all()
    # The face is about 15 x 20 cm: its area lies between 100 and 1000 cm².
    assert 100 < mesh.area < 1000


@needs_raw
def test_modes_reproduce_the_raw_files(model):
    neutral_raw = _read_v_lines(find_obj(RAW, "generic_neutral_mesh"))[:6706]
    np.testing.assert_array_equal(model.shapes(np.zeros((1, 2)), np.zeros((1, 3)))[0], neutral_raw)
    # Weight 1 on identity001 alone gives the identity file itself (file − neutral + neutral).
    ident = _read_v_lines(find_obj(RAW, "identity001"))[:6706]
    np.testing.assert_allclose(model.shapes([[0.0, 1.0]], np.zeros((1, 3)))[0], ident, atol=1e-12)
    jaw = _read_v_lines(find_obj(RAW, "jawOpen"))[:6706]
    np.testing.assert_allclose(
        model.shapes(np.zeros((1, 2)), [[1.0, 0.0, 0.0]])[0], jaw, atol=1e-12
    )
    assert model.expression_names == EXPRESSIONS


@needs_raw
def test_plain_obj_layout_equals_gzipped(tmp_path, model):
    for name in ("generic_neutral_mesh", "identity000", "identity001", "jawOpen"):
        src = find_obj(RAW, name)
        if src.suffix == ".gz":
            with gzip.open(src, "rb") as fin, open(tmp_path / f"{name}.obj", "wb") as fout:
                shutil.copyfileobj(fin, fout)
        else:
            shutil.copy(src, tmp_path / src.name)
    # Without vertex_indices.json the expression names come from the folder.
    plain = load_face_model(tmp_path, "narrow", n_identity_modes=2)
    assert plain.expression_names == ["jawOpen"]
    np.testing.assert_array_equal(plain.neutral, model.neutral)
    np.testing.assert_array_equal(plain.identity_modes, model.identity_modes)
    np.testing.assert_array_equal(plain.expression_modes[0], model.expression_modes[0])


def test_missing_raw_data_names_the_layout(tmp_path):
    with pytest.raises(FileNotFoundError, match="FaceXModel.*USC-ICT/ICT-FaceKit"):
        load_face_model(tmp_path / "nowhere")
    (tmp_path / "generic_neutral_mesh.obj").write_text("v 0 0 0\n")
    with pytest.raises(FileNotFoundError, match=r"identity000\.obj"):
        find_obj(tmp_path, "identity000")


def test_factor_sampling_is_sparse_and_identity_major():
    cfg = ICTFaceConfig(n_identities=20, n_expression_types=6, expressions_per_identity=3)
    names = [f"e{j}" for j in range(10)]
    fac = sample_face_factors(cfg, 5, names)
    assert fac["identity_weights"].shape == (60, 5)
    np.testing.assert_array_equal(fac["identity"], np.repeat(np.arange(20), 3))
    # One identity keeps its weights across its expressions; distinct types per identity.
    w = fac["identity_weights"].reshape(20, 3, 5)
    assert np.ptp(w, axis=1).max() == 0
    assert all(len(set(t)) == 3 for t in fac["expression"].reshape(20, 3))
    ex = fac["expression_weights"]
    assert ((ex >= 0) & (ex <= 1)).all()
    active = (ex > 0).sum(axis=1)
    assert (active[fac["expression"] == 0] == 0).all()
    assert ((active[fac["expression"] > 0] >= 1) & (active[fac["expression"] > 0] <= 3)).all()
    assert set(fac["expression_name"][fac["expression"] == 0]) <= {"neutral"}


@needs_raw
def test_prepared_file_sanity(small_file):
    with open_dataset(small_file) as ds:
        assert ds.shared_faces and ds.n_shapes == 20
        verts, faces = ds.load_vertices(), ds.load_faces()
        n = verts.shape[1]
        assert abs(n - 600) <= 0.05 * 600
        ev = ds.evals
        labels, factors = ds.labels, ds.factors
        split = {s: ds.split_indices(s) for s in ("train", "val", "test")}
        points, point_index = ds.points, ds.point_index
        variants = {name: ds.variant(name) for name in ds.variant_names}
    # λ positive and ascending.
    assert np.isfinite(ev).all() and (ev > 0).all() and (np.diff(ev, axis=1) >= 0).all()
    # Every shape is one manifold piece of positive area in cm².
    check_manifold(faces)
    for v in verts:
        mesh = trimesh.Trimesh(v, faces, process=False)
        assert (mesh.area_faces > 0).all() and 100 < mesh.area < 1000
    # Unseen subjects: identity sets of the splits are disjoint and cover all identities.
    ids = {s: set(labels["identity"][rows].tolist()) for s, rows in split.items()}
    assert not (ids["train"] & ids["val"] or ids["train"] & ids["test"] or ids["val"] & ids["test"])
    assert set().union(*ids.values()) == set(range(10))
    # The stored factors regenerate the stored shapes with the same template model.
    model = load_face_model(RAW, "narrow", n_identity_modes=3, expressions=EXPRESSIONS)
    model = model.to_template(600)
    np.testing.assert_array_equal(model.faces, faces)
    rebuilt = model.shapes(factors["identity_weights"], factors["expression_weights"])
    np.testing.assert_allclose(verts, rebuilt, atol=1e-4)
    np.testing.assert_array_equal(points, verts[:, point_index])
    assert point_index.size == round(0.2 * n)
    # Resolution variants: test shapes only, near the target size, spectra close to the
    # full-resolution ones (decimation changes λ by a few % at most on such smooth faces).
    for res, var in zip((300, 150), (variants["res300"], variants["res150"]), strict=True):
        np.testing.assert_array_equal(np.sort(var.source_index), split["test"])
        for v in var.vertices:
            assert abs(len(v) - res) <= 0.05 * res
        rel = np.abs(var.evals[:, :5] / ev[var.source_index, :5] - 1)
        assert rel.max() < 0.15


@needs_raw
def test_nonuniform_points_lie_on_the_test_surfaces(small_file):
    import h5py

    with h5py.File(small_file, "r") as f:
        pts = f["points_nonuniform"][()]
        rows = f["points_nonuniform_source_index"][()]
    with open_dataset(small_file) as ds:
        verts, faces = ds.load_vertices(), ds.load_faces()
        np.testing.assert_array_equal(rows, ds.split_indices("test"))
        p = ds.point_index.size
    assert pts.shape == (len(rows), p, 3)
    for cloud, row in zip(pts, rows, strict=True):
        mesh = trimesh.Trimesh(verts[row], faces, process=False)
        _, dist, _ = trimesh.proximity.closest_point(mesh, cloud)
        assert dist.max() < 1e-4


@needs_raw
def test_stored_face_model_reproduces_the_prepared_shapes(small_file):
    from spec2shape.data.linear_model import read_linear_model

    model = read_linear_model(small_file)
    with open_dataset(small_file) as ds:
        verts, factors = ds.load_vertices(), ds.factors
    # 3 identity + 3 expression modes; coefficients = the stored factors, in that order.
    assert model.size == 6 and model.factor_names == ["identity_weights", "expression_weights"]
    coef = np.hstack([factors["identity_weights"], factors["expression_weights"]])
    np.testing.assert_array_equal(model.coefficients, coef)
    # To float32 rounding of the stored vertices (|x| < 20 cm: spacing < 2e-6).
    np.testing.assert_allclose(model.shapes(coef), verts, atol=4e-6, rtol=0)


def test_ood_sets_widen_identities_and_use_new_expression_combinations():
    names = [f"blend{j}" for j in range(30)]
    cfg = ICTFaceConfig(n_identities=40, ood_identities=200, ood_expression_identities=20,
                        ood_expression_types=15, ood_max_active=4)  # fmt: skip
    fac = sample_face_factors(cfg, 50, names)
    ood = sample_ood_factors(cfg, 50, names, fac["prototypes"])
    # The in-distribution draws do not depend on the OOD options.
    plain = sample_face_factors(ICTFaceConfig(n_identities=40), 50, names)
    for key in plain:
        np.testing.assert_array_equal(fac[key], plain[key])
    wide = ood["split"] == "ood_identity"
    assert wide.sum() == 200 * 5 and (ood["split"] == "ood_expression").sum() == 20 * 5
    # Identity weights ~ N(0, 2²) vs N(0, 1) in training (200 identities × 50 weights).
    assert ood["identity_weights"][wide].std() == pytest.approx(2.0, rel=0.05)
    assert fac["identity_weights"].std() == pytest.approx(1.0, rel=0.1)
    # The wide identities show training prototypes; the others only unseen combinations.
    train_sets = {frozenset(np.flatnonzero(p)) for p in fac["prototypes"]}
    sets_of = [frozenset(np.flatnonzero(w)) for w in ood["expression_weights"]]
    assert all(s in train_sets for s, w in zip(sets_of, wide, strict=True) if w)
    new = [s for s, w in zip(sets_of, wide, strict=True) if not w]
    assert new and not any(s in train_sets for s in new) and all(1 <= len(s) <= 4 for s in new)
    # Identity and prototype ids continue after the training ones.
    assert ood["identity"].min() == 40 and ood["expression"][~wide].min() >= 12
    # Files made before the options existed keep their provenance parameters.
    assert not any(key.startswith("ood_") for key in ICTFaceConfig().parameters(60))


@needs_raw
def test_full_region_is_the_leading_polygons():
    """README: the full face area is polygons [0:9229] (quads) over vertices [0:9408]; an
    outside polygon's triangle that uses only such vertices (21,063) must not be kept."""
    full = load_face_model(RAW, "full", n_identity_modes=1, expressions=["jawOpen"])
    assert full.neutral.shape == (9409, 3) and full.faces.shape == (18460, 3)
    opener = gzip.open if find_obj(RAW, "generic_neutral_mesh").suffix == ".gz" else open
    with opener(find_obj(RAW, "generic_neutral_mesh"), "rt") as fh:
        polygons = [
            [int(tok.split("/")[0]) - 1 for tok in line.split()[1:]]
            for line in fh
            if line.startswith("f ")
        ][:9230]
    # Triangles 2i, 2i+1 cover polygon i's four vertices, in file order.
    for i in (0, 1, 4000, 9229):
        assert set(full.faces[2 * i]) | set(full.faces[2 * i + 1]) == set(polygons[i])
    check_manifold(full.faces)
    assert connected_components(full.faces, 9409)[0] == 1


def test_sequence_protocol_is_comas():
    cfg = ICTFaceConfig(protocol="sequences", n_identity_modes=4)
    names = [f"e{i}" for i in range(20)]
    fac = sample_sequence_factors(cfg, 4, names)
    split, ident = fac["split"], fac["identity"]
    # 11 training identities × 12 sequences × 14 frames; val / test: one identity, 100 frames.
    assert (split == "train").sum() == 11 * 12 * 14 == 1848
    assert (split == "val").sum() == (split == "test").sum() == 100
    assert cfg.n_identities == 13
    assert np.unique(ident[split == "test"]).tolist() == [12]
    assert not set(ident[split == "test"]) & set(ident[split == "train"])
    # Every training identity performs all 12 expressions at intensities 1/14 .. 14/14.
    for s in range(11):
        rows = ident == s
        assert sorted(set(fac["expression"][rows])) == list(range(12))
        first = rows & (fac["expression"] == 0)
        np.testing.assert_allclose(fac["intensity"][first], np.arange(1, 15) / 14)
    # A frame is the identity's own extreme expression scaled by the intensity: the weights
    # of one sequence are proportional, their support is the prototype's.
    seq = (ident == 3) & (fac["expression"] == 5)
    w = fac["expression_weights"][seq]
    extreme = w[-1]
    np.testing.assert_allclose(w, fac["intensity"][seq][:, None] * extreme, rtol=1e-12)
    proto = fac["prototypes"][5]
    assert (np.flatnonzero(extreme) == np.flatnonzero(proto)).all()
    ratio = extreme[proto > 0] / proto[proto > 0]  # the identity's U(0.7, 1) variation
    assert ((ratio >= 0.7 - 1e-12) & (ratio <= 1.0)).all()
    # Identity weights are constant within an identity and differ between identities.
    assert np.ptp(fac["identity_weights"][ident == 3], axis=0).max() == 0
    assert not np.allclose(fac["identity_weights"][ident == 3][0], fac["identity_weights"][0])
    # The sequence options stay out of the random protocol's provenance (older files match).
    assert "protocol" not in ICTFaceConfig().parameters(60)
    assert cfg.parameters(60)["identities_per_split"] == [11, 1, 1]
    with pytest.raises(ValueError, match="not defined for protocol='sequences'"):
        ICTFaceConfig(protocol="sequences", ood_identities=2)


@needs_raw
def test_fold_file_holds_every_folds_rows(tmp_path):
    """--folds: one file with every fold's test sub-sample re-meshed, the fold definition
    stored; fold 0's shapes are the plain file's."""
    from spec2shape.data.datamodules import SpectralDataModule

    kw = dict(
        region="full", template_vertices=400, n_identity_modes=3, expressions=EXPRESSIONS,
        n_expression_types=2, expressions_per_identity=1, max_active=2, resolutions=(200,),
        options=PrepOptions(K=6, order=1, workers=1, progress=False),
        protocol="sequences", frames_per_sequence=3,
        identities_per_split=(3, 1, 1), eval_shapes=2,
    )  # fmt: skip
    path = prepare_ict_face(RAW, tmp_path / "folds.h5", folds=4, **kw)
    plain = prepare_ict_face(RAW, tmp_path / "plain.h5", **kw)
    with open_dataset(path) as ds:
        ident = ds.labels["identity"]
        (variant,) = [ds.variant(name) for name in ds.variant_names]
        assert ds.spectra_complete and ds.n_shapes == 5 * 6  # every subject's 6 frames
    tested = set()
    for i in range(4):
        dm = SpectralDataModule(path, k=6, fold=i)
        dm.setup()
        test, val = dm.split_indices("test"), dm.split_indices("val")
        assert set(ident[test]) == {4 - i} and len(test) == len(val) == 2
        assert not set(ident[val]) & set(ident[test])
        assert not set(ident[dm.split_indices("train")]) & (set(ident[val]) | set(ident[test]))
        assert set(test.tolist()) <= set(variant.source_index.tolist())
        tested |= set(ident[test])
    assert len(tested) == 4 and len(variant.source_index) == 4 * 2
    # Fold 0 = the plain file: the same training, validation and test shapes and spectra.
    a, b = SpectralDataModule(path, k=6, fold=0), SpectralDataModule(plain, k=6)
    for name in ("train", "val", "test"):
        np.testing.assert_array_equal(a.split_shapes(name), b.split_shapes(name))
        np.testing.assert_allclose(a.split_evals(name), b.split_evals(name), rtol=1e-9)
