"""SpectralDataModule: batch contract, splits, point modes, variants, preparation."""

import logging

import numpy as np
import pytest
import torch
import trimesh

from spec2shape.data import write_dataset
from spec2shape.data.datamodules import SpectralDataModule

N, K = 10, 8
SPLIT = ["train"] * 6 + ["val"] * 2 + ["test"] * 2


@pytest.fixture(scope="module")
def mesh():
    m = trimesh.creation.icosphere(subdivisions=1)  # 42 vertices
    return np.asarray(m.vertices), np.asarray(m.faces)


def _evals(n=N):
    # Distinct, ascending rows: row i is i + (1..K)/10, so batches can be matched to rows.
    return np.arange(n)[:, None] + np.arange(1, K + 1)[None] / 10.0


def _write(path, mesh, split=SPLIT, points=False, evals=True, variants=None):
    v, f = mesh
    scales = 1.0 + np.arange(N) / 10.0
    verts = v[None] * scales[:, None, None]
    return write_dataset(
        path,
        vertices=verts,
        faces=f,
        K=K,
        split=split,
        points=verts[:, :20] if points else None,
        evals=_evals() if evals else None,
        evals_meta={"order": 3},
        variants=variants,
    )


def test_mesh_mode_batches(tmp_path, mesh):
    path = _write(tmp_path / "d.h5", mesh)
    dm = SpectralDataModule(path, k=5, batch_size=4)
    dm.prepare_data()
    dm.setup("fit")
    assert (dm.n_vertices, dm.dim, dm.k, dm.n_points) == (42, 3, 5, None)
    assert dm.faces.dtype == np.int64 and dm.faces.shape == (80, 3)
    np.testing.assert_array_equal(dm.faces, mesh[1])
    assert dm.split_sizes == {"train": 6, "val": 2, "test": 2}
    rows = []
    for batch in dm.train_dataloader():
        assert batch["vertices"].dtype == torch.float32 and batch["vertices"].shape[1:] == (42, 3)
        assert batch["evals"].dtype == torch.float32 and batch["evals"].shape[1] == 5
        assert batch["index"].dtype == torch.int64
        idx = batch["index"].numpy()
        np.testing.assert_allclose(batch["evals"].numpy(), _evals()[idx, :5], rtol=1e-6)
        # Row i is the sphere scaled by 1 + i/10.
        radius = batch["vertices"].norm(dim=-1).mean(dim=-1).numpy()
        np.testing.assert_allclose(radius, 1.0 + idx / 10.0, rtol=1e-5)
        rows.extend(idx.tolist())
    assert sorted(rows) == list(range(6))
    assert [b["index"].tolist() for b in dm.test_dataloader()] == [[8, 9]]
    np.testing.assert_allclose(dm.train_evals(), _evals()[:6, :5])
    assert dm.train_shapes().shape == (6, 42, 3)


def test_shuffle_changes_with_epoch(tmp_path, mesh):
    dm = SpectralDataModule(_write(tmp_path / "d.h5", mesh), k=3, batch_size=6)
    loader = dm.train_dataloader()
    orders = []
    for epoch in range(3):
        loader.sampler.set_epoch(epoch)
        orders.append(next(iter(loader))["index"].tolist())
    assert len({tuple(o) for o in orders}) > 1 and all(sorted(o) == list(range(6)) for o in orders)
    loader.sampler.set_epoch(1)
    assert next(iter(loader))["index"].tolist() == orders[1]  # reproducible from the seed


def test_points_from_vertices_fixed_and_resampled(tmp_path, mesh):
    path = _write(tmp_path / "d.h5", mesh)
    fixed = SpectralDataModule(path, k=4, mode="points", n_points=12, batch_size=10)
    assert fixed.n_points == 12
    batch = next(iter(fixed.val_dataloader()))
    assert batch["points"].shape == (2, 12, 3) and batch["points"].dtype == torch.float32
    # The points are vertices of that very shape, the same subset for every shape.
    verts = mesh[0][None] * (1.0 + batch["index"].numpy()[:, None, None] / 10.0)
    dist = np.linalg.norm(batch["points"].numpy()[:, :, None] - verts[:, None], axis=-1)
    nearest = dist.argmin(axis=-1)
    assert dist.min(axis=-1).max() < 1e-6 and (nearest == nearest[0]).all()
    assert len(set(nearest[0].tolist())) == 12

    dm = SpectralDataModule(
        path, k=4, mode="points", n_points=12, resample_points=True, batch_size=6, seed=3
    )
    loader = dm.train_dataloader()
    epochs = []
    for epoch in range(2):
        loader.sampler.set_epoch(epoch)
        b = next(iter(loader))
        epochs.append({i: p for i, p in zip(b["index"].tolist(), b["points"].numpy(), strict=True)})
    assert not all(np.array_equal(epochs[0][i], epochs[1][i]) for i in range(6))
    val = [next(iter(dm.val_dataloader()))["points"] for _ in range(2)]
    torch.testing.assert_close(val[0], val[1])  # evaluation points never change


def test_stored_points(tmp_path, mesh):
    dm = SpectralDataModule(
        _write(tmp_path / "d.h5", mesh, points=True), k=4, mode="points", batch_size=10
    )
    batch = next(iter(dm.train_dataloader()))
    assert dm.n_points == 20 and batch["points"].shape == (6, 20, 3)
    idx = batch["index"].numpy()
    expected = mesh[0][None, :20] * (1.0 + idx[:, None, None] / 10.0)
    np.testing.assert_allclose(batch["points"].numpy(), expected, rtol=1e-6)
    assert dm.train_shapes().shape == (6, 20, 3)
    with pytest.raises(ValueError, match="exceeds the 20 points"):
        SpectralDataModule(
            _write(tmp_path / "e.h5", mesh, points=True), k=4, mode="points", n_points=30
        ).setup()


def test_k_too_large_and_missing_evals(tmp_path, mesh):
    with pytest.raises(ValueError, match=r"stores K=8 eigenvalues, k=30 requested.*--k 30"):
        SpectralDataModule(_write(tmp_path / "d.h5", mesh), k=30).setup()
    with pytest.raises(ValueError, match=r"not computed for 10 of 10.*compute_spectra.py"):
        SpectralDataModule(_write(tmp_path / "e.h5", mesh, evals=False), k=3).setup()


def test_no_val_split_is_reported(tmp_path, mesh, caplog):
    path = _write(tmp_path / "d.h5", mesh, split=["train"] * 8 + ["test"] * 2)
    dm = SpectralDataModule(path, k=3)
    with caplog.at_level(logging.WARNING):
        dm.setup()
    assert "has no 'val' split: validation is skipped" in caplog.text
    assert dm.val_dataloader() == []
    with pytest.raises(ValueError, match=r"no 'val' split; the file has \['test', 'train'\]"):
        dm.split_indices("val")


def test_prepare_data(tmp_path, mesh):
    path = tmp_path / "sub" / "synthetic.h5"
    hint = "run `python data_prep/synthetic.py --out sub/synthetic.h5`"
    with pytest.raises(FileNotFoundError, match=r"synthetic\.h5 does not exist; run `python"):
        SpectralDataModule(path, prepare_hint=hint).prepare_data()
    calls = []

    def prepare(p):
        calls.append(p)
        _write(p, mesh)

    dm = SpectralDataModule(path, k=3, prepare=prepare)
    dm.prepare_data()
    dm.prepare_data()  # exists now: not prepared twice
    assert calls == [path]
    dm.setup()
    assert dm.split_sizes["train"] == 6
    with pytest.raises(RuntimeError, match="without creating"):
        SpectralDataModule(tmp_path / "x.h5", prepare=lambda p: None).prepare_data()


def test_variants_and_mesh_mode_needs_shared_faces(tmp_path, mesh):
    small = trimesh.creation.icosphere(subdivisions=0)
    var = {
        "res12": {
            "vertices": [small.vertices, 2 * small.vertices],
            "faces": [small.faces, small.faces],
            "source_index": [8, 9],
            "evals": np.array([np.arange(1.0, K + 1), np.arange(2.0, K + 2)]),
        }
    }
    dm = SpectralDataModule(_write(tmp_path / "d.h5", mesh, variants=var), k=4)
    v = dm.variants["res12"]
    assert len(v.vertices) == 2 and v.vertices[1].shape == (12, 3)
    assert v.faces[0].dtype == np.int64
    np.testing.assert_array_equal(v.evals, [[1, 2, 3, 4], [2, 3, 4, 5]])
    np.testing.assert_array_equal(v.source_index, [8, 9])

    ragged = write_dataset(
        tmp_path / "r.h5",
        vertices=[mesh[0], small.vertices],
        faces=[mesh[1], small.faces],
        K=2,
        split=["train", "test"],
        evals=np.ones((2, 2)),
    )
    with pytest.raises(ValueError, match="mesh mode needs one faces array, use mode='points'"):
        SpectralDataModule(ragged, k=2).setup()
    dm = SpectralDataModule(ragged, k=2, mode="points", n_points=10)
    assert next(iter(dm.test_dataloader()))["points"].shape == (1, 10, 3)
    assert dm.faces is None and dm.n_vertices is None


def test_lightning_fit_resamples_each_epoch(tmp_path, mesh):
    """Under a Trainer, set_epoch drives the resampling, also with persistent workers."""
    import pytorch_lightning as pl

    seen = []

    class Probe(pl.LightningModule):
        def __init__(self):
            super().__init__()
            self.w = torch.nn.Parameter(torch.zeros(()))

        def training_step(self, batch, _):
            seen.append((self.current_epoch, batch["index"].tolist(), batch["points"].clone()))
            return (self.w - batch["evals"].mean()) ** 2

        def configure_optimizers(self):
            return torch.optim.SGD(self.parameters(), lr=0.1)

    dm = SpectralDataModule(
        _write(tmp_path / "d.h5", mesh),
        k=3,
        mode="points",
        n_points=8,
        resample_points=True,
        batch_size=6,
        num_workers=1,
    )
    trainer = pl.Trainer(
        max_epochs=2,
        accelerator="cpu",
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        limit_val_batches=0,
    )
    trainer.fit(Probe(), datamodule=dm)
    (e0, i0, p0), (e1, i1, p1) = seen
    assert (e0, e1) == (0, 1) and i0 != i1  # reshuffled
    by_row = [dict(zip(i, p, strict=True)) for i, p in ((i0, p0), (i1, p1))]
    assert not all(torch.equal(by_row[0][r], by_row[1][r]) for r in range(6))


def test_points_from_vertices_with_a_fraction_resamples_each_epoch(tmp_path):
    """The paper's PointNet input: ≈20 % of the vertices, a fresh subset every epoch, even
    when the file stores a fixed point subset."""
    from spec2shape.data.store import write_dataset

    rng = np.random.default_rng(0)
    vertices = rng.normal(size=(6, 50, 3))
    path = write_dataset(
        tmp_path / "p.h5",
        vertices=vertices,
        faces=np.array([[0, 1, 2]]),
        K=3,
        evals=np.sort(rng.uniform(1, 2, (6, 3)), axis=1),
        split=["train"] * 4 + ["val", "test"],
        points=vertices[:, :5],
        point_index=np.arange(5),
    )
    stored = SpectralDataModule(path, k=3, mode="points", batch_size=4)
    assert stored.n_points == 5  # the stored subset by default
    dm = SpectralDataModule(
        path,
        k=3,
        mode="points",
        batch_size=4,
        n_points=0.2,
        resample_points=True,
        points_from="vertices",
    )
    assert dm.n_points == 10  # 20 % of 50 vertices
    assert next(iter(dm.train_dataloader()))["points"].shape == (4, 10, 3)
    train = dm._datasets["train"]  # items are (row, epoch) pairs under resampling
    first, second = train[0, 0]["points"], train[0, 1]["points"]
    assert not torch.equal(first, second)  # a new subset of the same shape's vertices
    rows = {tuple(v) for v in vertices[int(train.rows[0])].astype(np.float32)}
    assert all(tuple(p) in rows for p in second.numpy())
    with pytest.raises(ValueError, match="points_from"):
        SpectralDataModule(path, k=3, mode="points", points_from="surface")
