"""Decoder limits D(E(X)) of the fixed linear latents on the comparison file (no training).

PCA with 30 / 153 / 239 components and the stored ICT face model (153 coefficients), fitted
as model=pca / model=ict_basis fit them at the start of training (here without the model's
coordinate normalisation, which does not change a linear least-squares fit); NN and mean
shape for reference. Errors: mean over shapes of the mean squared vertex distance (cm²).

    python docs/results/parametric/decoder_limits.py /work/data-cache/i16/ict_ood.h5
"""

import sys

import numpy as np
import torch

from spec2shape.data.datamodules import SpectralDataModule
from spec2shape.data.store import open_dataset
from spec2shape.evaluation.baselines import nearest_neighbor_spectrum
from spec2shape.models.components import LinearDecoder, LinearEncoder

SETS = ("test", "ood_identity", "ood_expression")


def main(path: str) -> None:
    torch.set_num_threads(1)
    dm = SpectralDataModule(path, k=30)
    dm.setup()
    with open_dataset(path) as ds:
        vertices, evals = ds.load_vertices().astype(np.float64), ds.evals_for(30)
        rows = {s: ds.split_indices(s) for s in SETS}
    train = dm.train_shapes().astype(np.float64)

    def error(pred, s):
        return float(((pred - vertices[rows[s]]) ** 2).sum(-1).mean())

    print("| latent, D(E(X)) | " + " | ".join(f"{s} ({len(rows[s])})" for s in SETS) + " |")
    print("|---|" + "---:|" * len(SETS))
    for basis, c in (("pca", 30), ("pca", 153), ("pca", 239), ("stored", 153)):
        enc = LinearEncoder(dm.n_vertices, 3, c, basis)
        dec = LinearDecoder(dm.n_vertices, 3, c, basis)
        dec.fit_to_data(dm, torch.zeros(1, 3), torch.ones(()), encoder=enc)
        with torch.no_grad():
            rec = {s: dec(enc(torch.as_tensor(vertices[rows[s]]).float())).double() for s in SETS}
        print(
            f"| {basis} {c} | " + " | ".join(f"{error(rec[s].numpy(), s):.4f}" for s in SETS) + " |"
        )
    nn = {s: train[nearest_neighbor_spectrum(dm.train_evals(), evals[rows[s]])] for s in SETS}
    print("| NN (spectrum) | " + " | ".join(f"{error(nn[s], s):.4f}" for s in SETS) + " |")
    print("| mean shape | " + " | ".join(f"{error(train.mean(0), s):.4f}" for s in SETS) + " |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "data/ict_ood.h5")
