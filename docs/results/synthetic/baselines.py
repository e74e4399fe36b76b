"""Closed-form baselines of shape from spectrum on a synthetic file (no training).

For one dataset file (``--data``) and k eigenvalues, on its test split, the mean over test
shapes of the mean squared vertex distance (m², the Table-1 metric) of:

* ``mean``: the training mean shape;
* ``nn``: the training shape of the nearest spectrum (Euclidean, raw λ1..λk; the project's
  ``nearest_neighbor_spectrum``);
* ``ridge``: the project's ridge λ → X (``select_ridge``, weight chosen on val);
* ``oracle_krr``: the spectrum oracle, a strong non-parametric regressor λ → X: kernel
  ridge regression with a Gaussian kernel on the standardised log-eigenvalues, bandwidth and
  regularisation chosen on val (train+val refit is *not* done: train only, like the others);
  what the first k eigenvalues determine of the shape, up to the regressor's own error;
* ``factor_krr``: the same regressor from the true *style* factors (``factors/style_*``)
  → X: the shape variance that the style factors (what the spectrum can see) determine.

Usage: python docs/results/synthetic/baselines.py --data FILE --candidate NAME --out CSV
(appends one row per call).
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np
import torch

from spec2shape.data.store import open_dataset
from spec2shape.evaluation.baselines import nearest_neighbor_spectrum, select_ridge

GAMMAS = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0)
ALPHAS = (1e-8, 1e-6, 1e-4, 1e-2)


def msd(pred, target) -> float:
    return float(((pred - target) ** 2).sum(-1).mean(-1).mean())


def krr(x_tr, y_tr, x_va, y_va, x_te):
    """Gaussian-kernel ridge x → y (y flattened shapes), (γ, α) of the best val error."""
    mu, sd = x_tr.mean(0), x_tr.std(0)
    sd = np.where(sd > 0, sd, 1.0)
    a, b, c = ((x - mu) / sd for x in (x_tr, x_va, x_te))
    ym = y_tr.mean(0)
    yt = (y_tr - ym).reshape(len(y_tr), -1)
    d = a.shape[1]

    def gram(p, q, g):
        sq = (p**2).sum(1)[:, None] + (q**2).sum(1)[None] - 2 * p @ q.T
        return np.exp(-g / d * np.maximum(sq, 0))

    best = None
    for g in GAMMAS:
        kk = gram(a, a, g)
        kv = gram(b, a, g)
        w, v = np.linalg.eigh(kk)
        vty = v.T @ yt
        for al in ALPHAS:
            coef = v @ (vty / (w + al * len(a))[:, None])
            err = msd(ym + (kv @ coef).reshape(y_va.shape), y_va)
            if best is None or err < best[0]:
                best = (err, g, al, coef)
    _, g, al, coef = best
    return ym + (gram(c, a, g) @ coef).reshape((len(c),) + y_tr.shape[1:]), g, al


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--data", required=True)
    p.add_argument("--candidate", required=True)
    p.add_argument("--k", type=int, default=30)
    p.add_argument("--out", required=True)
    args = p.parse_args()
    t0 = time.perf_counter()
    with open_dataset(args.data) as ds:
        x = ds.load_vertices().astype(np.float64)
        lam = np.asarray(ds.evals, dtype=np.float64)[:, : args.k]
        idx = {s: np.asarray(ds.split_indices(s)) for s in ("train", "val", "test")}
        style = np.stack(
            [
                np.asarray(v, np.float64)
                for n, v in sorted(ds.factors.items())
                if n.startswith("style_") and np.ptp(v) > 0
            ],
            1,
        )
    tr, va, te = idx["train"], idx["val"], idx["test"]
    row = {
        "candidate": args.candidate,
        "data": Path(args.data).name,
        "k": args.k,
        "n_train": len(tr),
        "n_test": len(te),
        "n_vertices": x.shape[1],
    }
    row["mean"] = msd(x[tr].mean(0, keepdims=True), x[te])
    nn = nearest_neighbor_spectrum(torch.as_tensor(lam[tr]), torch.as_tensor(lam[te])).numpy()
    row["nn"] = msd(x[tr][nn], x[te])
    ridge = select_ridge(lam[tr], x[tr], lam[va], x[va])
    row["ridge"] = msd(ridge.predict(lam[te]), x[te])
    row["ridge_weight_per_n"] = ridge.weight / len(tr)
    pred, g, al = krr(np.log(lam[tr]), x[tr], np.log(lam[va]), x[va], np.log(lam[te]))
    row["oracle_krr"] = msd(pred, x[te])
    row["oracle_gamma"], row["oracle_alpha"] = g, al
    pred, g, al = krr(style[tr], x[tr], style[va], x[va], style[te])
    row["factor_krr"] = msd(pred, x[te])
    row["seconds"] = round(time.perf_counter() - t0, 1)
    append_row(Path(args.out), row, list(row))


def append_row(out: Path, row: dict, fields: list[str]) -> None:
    """Append ``row`` to the CSV ``out`` (its header first when the file is new); print it."""
    new = not out.exists()
    with out.open("a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        if new:
            w.writeheader()
        w.writerow(row)
    print(row)


if __name__ == "__main__":
    main()
