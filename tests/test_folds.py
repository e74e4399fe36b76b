"""Leave-one-subject-out folds of the COMA-like ICT benchmark: the fold definition the
preparation draws and stores, and SpectralDataModule(fold=i) reading it back."""

from __future__ import annotations

import numpy as np
import pytest

from helpers.datasets import compose_train
from helpers.folds import fold_file
from spec2shape.data.datamodules import SpectralDataModule
from spec2shape.data.store import open_dataset
from spec2shape.errors import InputError
from spec2shape.sources.ict_facekit import ICTFaceConfig, sample_sequence_factors

NAMES = [f"e{i}" for i in range(20)]


def test_folds_are_leave_one_subject_out_and_fold_0_is_the_plain_split():
    cfg = ICTFaceConfig(protocol="sequences", n_identity_modes=4, folds=6)
    fac = sample_sequence_factors(cfg, 4, NAMES)
    ident, folds = fac["identity"], fac["fold_split"]
    assert folds.shape == (6, ident.size) and ident.size == 13 * 168  # every frame stored
    assert fac["fold_test"].tolist() == [12, 11, 10, 9, 8, 7]  # 6 distinct test identities
    assert fac["fold_val"].tolist() == [11, 10, 9, 8, 7, 12]  # each fold its own
    for i in range(6):
        split = folds[i]
        subjects = {name: set(ident[split == name].tolist()) for name in ("train", "val", "test")}
        assert subjects["test"] == {12 - i} and subjects["val"] == {fac["fold_val"][i]}
        assert subjects["train"] == set(range(13)) - {12 - i, fac["fold_val"][i]}
        # No subject in two splits: every row of the test / val identity is test / val or
        # unused, never train.
        for name in ("val", "test"):
            (s,) = subjects[name]
            assert set(split[ident == s].tolist()) == {name, "unused"}
            assert (split == name).sum() == 100  # the 100-frame sub-sample
        assert (split == "train").sum() == 11 * 168
    # The rows ever tested (variants, clouds) are the six test subjects' sub-samples.
    assert set(ident[fac["eval_rows"]].tolist()) == set(range(7, 13))
    assert fac["eval_rows"].size == 600
    assert np.array_equal(
        np.sort(np.flatnonzero(np.isin(folds, ["test"]).any(0))), fac["eval_rows"]
    )
    # Fold 0 is the plain file's split with the same shapes (same draws, rows re-indexed).
    assert (fac["split"] == folds[0]).all()
    plain = sample_sequence_factors(
        ICTFaceConfig(protocol="sequences", n_identity_modes=4), 4, NAMES
    )
    for name in ("train", "val", "test"):
        mine, theirs = folds[0] == name, plain["split"] == name
        for key in ("identity", "identity_weights", "expression_weights", "intensity"):
            np.testing.assert_array_equal(fac[key][mine], plain[key][theirs])
    # Provenance: "folds" only in files that use it (older files keep matching).
    assert cfg.parameters(60)["folds"] == 6
    assert "folds" not in ICTFaceConfig(protocol="sequences").parameters(60)
    with pytest.raises(ValueError, match="folds"):
        ICTFaceConfig(protocol="sequences", folds=6, identities_per_split=(10, 2, 1))
    with pytest.raises(ValueError, match="folds"):
        ICTFaceConfig(protocol="sequences", folds=1)
    with pytest.raises(ValueError, match="sequences"):
        ICTFaceConfig(folds=6)


def test_datamodule_selects_the_folds_rows(tmp_path):
    path, fac = fold_file(tmp_path / "folds.h5")
    with open_dataset(path) as ds:
        ident = ds.labels["identity"]
    seen_test = set()
    for i in range(6):
        dm = SpectralDataModule(path, k=4, batch_size=4, fold=i)
        dm.setup()
        by = {
            name: set(ident[dm.split_indices(name)].tolist()) for name in ("train", "val", "test")
        }
        assert by["test"] == {6 - i} == {dm.fold_info["test_identity"]}
        assert by["val"] == {dm.fold_info["val_identity"]} and by["val"] != by["test"]
        assert not (by["train"] & by["val"]) and not (by["train"] & by["test"])
        assert by["train"] | by["val"] | by["test"] == set(range(7))
        assert dm.split_sizes == {"train": 5 * 10, "val": 4, "test": 4}
        # The variants are exactly the fold's test rows (others may be training shapes here).
        (v,) = dm.variants.values()
        assert sorted(v.source_index.tolist()) == dm.split_indices("test").tolist()
        assert len(v.vertices) == len(v.faces) == len(v.evals) == 4
        # The loaders serve those rows.
        served = {int(r) for b in dm.test_dataloader() for r in b["index"]}
        assert served == set(dm.split_indices("test").tolist())
        seen_test |= by["test"]
    assert len(seen_test) == 6
    with pytest.raises(InputError, match="out of range: the file stores 6 folds"):
        SpectralDataModule(path, k=4, fold=6).setup()
    # Without data.fold the file is fold 0 (its split field), all variants.
    dm = SpectralDataModule(path, k=4)
    dm.setup()
    fold0 = SpectralDataModule(path, k=4, fold=0)
    fold0.setup()
    for name in ("train", "val", "test"):
        assert dm.split_indices(name).tolist() == fold0.split_indices(name).tolist()
    assert len(next(iter(dm.variants.values())).source_index) == 6 * 4


def test_fold_on_a_file_without_folds_is_refused(tmp_path):
    path, _ = fold_file(tmp_path / "plain.h5", with_folds=False)
    with pytest.raises(InputError, match="stores no folds"):
        SpectralDataModule(path, k=4, fold=0).setup()


def test_fold_config():
    cfg = compose_train("experiment=ict_coma_mesh", "data=ict_coma_folds", "data.fold=3")
    assert cfg.data.fold == 3 and cfg.data.path.endswith("ict_coma_folds.h5")
    assert "--folds 6" in cfg.data.prepare_hint
    assert compose_train("experiment=ict_coma_mesh").data.fold is None


def test_applications_read_the_runs_fold_not_the_split_field(tmp_path):
    """RunData (apply.py, the explorer, the benchmarks) takes a fold run's splits from its
    data.fold, the rows the training run had — not the file's fold-0 ``split`` field."""
    from omegaconf import OmegaConf

    from spec2shape.runs.inputs import RunData

    path, _ = fold_file(tmp_path / "folds.h5")
    for i in (0, 3):
        dm = SpectralDataModule(path, k=4, batch_size=4, fold=i)
        dm.setup()
        data = RunData.open(path, 4, config=OmegaConf.create({"path": str(path), "fold": i}))
        for name in ("train", "val", "test"):
            assert data.rows(name).tolist() == dm.split_indices(name).tolist(), (i, name)
    plain = RunData.open(path, 4, config=OmegaConf.create({"path": str(path), "fold": None}))
    assert plain.rows("test").tolist() == data_rows_fold0(path)


def data_rows_fold0(path):
    dm = SpectralDataModule(path, k=4, batch_size=4, fold=0)
    dm.setup()
    return dm.split_indices("test").tolist()
