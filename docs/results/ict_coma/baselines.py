"""The training-free baselines of docs/results/ict_coma/README.md for k = 15 / 30 / 60.

    python docs/results/ict_coma/baselines.py data/ict_coma.h5
    python docs/results/ict_coma/baselines.py data/ict_coma_folds.h5 --fold 3   # one fold

NN by spectrum, ridge regression λ → X (fit on train, weight chosen on val), the training
mean shape, and the floor of a *linear* autoencoder with the mesh MLP's code size (latent
dim = k, conf/model/mesh_mlp.yaml): the test shapes projected on the training shapes' first
k principal components, which needs no spectrum and is the same in every column (the error
D(E(X)) would have if the MLP autoencoder were as good as PCA). On the test split at full
resolution and on every resolution variant (input: the variant's spectrum; target: the
full-resolution test shape), with the metric of Table 1 (mean squared vertex distance,
×1e-5 m²). The same functions as the ShapeFromSpectrumTable callback
(spec2shape.evaluation.baselines), so the k = 30 NN / ridge / mean rows equal every run's
table.
"""

from __future__ import annotations

import sys

import numpy as np

from spec2shape.data.datamodules import SpectralDataModule
from spec2shape.data.schema import length_unit_metres
from spec2shape.evaluation.baselines import nearest_neighbor_spectrum, select_ridge
from spec2shape.evaluation.tables import resolution_columns


def _err(pred: np.ndarray, target: np.ndarray) -> float:
    return float(((pred - target) ** 2).sum(-1).mean(-1).mean())


def _pca_floor(train_x: np.ndarray, test_x: np.ndarray, rank: int) -> float:
    centre = train_x.mean(0)
    _, _, vt = np.linalg.svd((train_x - centre).reshape(len(train_x), -1), full_matrices=False)
    basis = vt[:rank]
    y = (test_x - centre).reshape(len(test_x), -1)
    return _err(((y @ basis.T) @ basis).reshape(test_x.shape), test_x - centre)


def main(argv: list[str]) -> int:
    fold = None
    if len(argv) == 3 and argv[1] == "--fold":
        fold, argv = int(argv[2]), argv[:1]
    if len(argv) != 1:
        print(__doc__)
        return 2
    for k in (15, 30, 60):
        dm = SpectralDataModule(argv[0], k=k, fold=fold)
        dm.setup("fit")
        scale = length_unit_metres(dm.length_unit) ** 2 / 1e-5  # data unit² → ×1e-5 m²
        train_x = dm.train_shapes().astype(np.float64)
        train_l = dm.train_evals()
        ridge = select_ridge(train_l, train_x, dm.split_evals("val"), dm.split_shapes("val"))
        test_rows = dm.split_indices("test")
        shapes = dm.split_shapes("test").astype(np.float64)
        target = dict(zip(test_rows.tolist(), shapes, strict=True))
        inputs = {"full": (dm.split_evals("test"), test_rows)}
        for name, v in dm.variants.items():
            inputs[name] = (np.asarray(v.evals, np.float64), np.asarray(v.source_index))
        cols = resolution_columns(dm.variants)
        rows: dict[str, list[float]] = {"NN (spectrum)": [], "ridge λ → X": [], "mean shape": []}
        pca = _pca_floor(train_x, shapes, k)  # the mesh MLP's latent_dim is k
        rows[f"PCA-{k} code (linear-autoencoder floor)"] = [pca] * len(cols)
        for col in cols:
            lam, src = inputs[col]
            y = np.stack([target[int(r)] for r in src])
            rows["NN (spectrum)"].append(_err(train_x[nearest_neighbor_spectrum(train_l, lam)], y))
            rows["ridge λ → X"].append(_err(ridge.predict(lam), y))
            rows["mean shape"].append(_err(np.broadcast_to(train_x.mean(0), y.shape), y))
        print(f"\nk = {k}: ridge weight {ridge.weight:.3g} = N · {ridge.weight / len(train_l):.3g}")
        print("| method | " + " | ".join(cols) + " |")
        print("|---|" + "---:|" * len(cols))
        for name, values in rows.items():
            print(f"| {name} | " + " | ".join(f"{v * scale:.2f}" for v in values) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
