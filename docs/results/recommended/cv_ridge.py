"""The strongest linear baseline: ridge λ → X with the weight chosen by leave-one-identity-out
cross-validation over the training rows (no validation split, no training), as a record CSV.

    python docs/results/recommended/cv_ridge.py DATA.h5 OUT.csv [--folds 0 1 2 3 4 5]

The same map as the ``ridge`` row of every run (standardised λ1..λk → vertices,
``evaluation.baselines``), only the weight differs: the project's ridge takes the weight of
the smallest error on the validation split (one subject on the COMA-like folds), this one
the weight of ``baselines.ridge.select_weight_grouped`` over the training identities
(``labels/identity``; 5 random folds without it), i.e. the rule π's ridge part of the
recommended model uses. Evaluated on the test split at full resolution and on every
re-meshed variant (``res*``), and on every ``ood_*`` split, with the target always the
full-resolution shape. One line per (fold, set) in the record format
(``spec2shape.evaluation.callbacks.record``; ``metric`` = ``ridge_cv``, unit ×1e-5 m²);
deterministic, so one "run" per fold.
"""

from __future__ import annotations

import argparse
import sys
import uuid
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "src"))

from spec2shape.baselines.ridge import ridge_design, select_weight_grouped  # noqa: E402
from spec2shape.data.datamodules import SpectralDataModule  # noqa: E402
from spec2shape.data.schema import length_unit_metres  # noqa: E402
from spec2shape.data.store import open_dataset  # noqa: E402
from spec2shape.evaluation.callbacks.record import append_records, git_state  # noqa: E402


def _error(pred: np.ndarray, x: np.ndarray) -> float:
    return float(((pred - x) ** 2).sum(-1).mean(-1).mean())


def fold_rows(path: Path, fold: int | None, k: int) -> list[dict]:
    dm = SpectralDataModule(path, k=k, fold=fold)
    dm.setup("fit")
    lam, x = dm.train_evals(), dm.train_shapes().astype(np.float64)
    groups = dm.train_labels("identity")
    best, _ = select_weight_grouped(lam, x.reshape(len(x), -1), groups)
    design = ridge_design(lam, x.reshape(len(x), -1))
    w = design.n_rows * best

    def predict(evals):
        return design.predict(evals, w).reshape(len(evals), *x.shape[1:])

    test_x = dm.split_shapes("test").astype(np.float64)
    sets = {"full": _error(predict(dm.split_evals("test")), test_x)}
    for name, (lam, where) in dm.split_variant_evals("test").items():
        sets[name] = _error(predict(lam), test_x[where])
    with open_dataset(path) as ds:
        vertices, evals = ds.load_vertices(), ds.evals_for(k)
        for name in ds.split_names:
            if name.startswith("ood_"):
                rows = ds.split_indices(name)
                sets[name] = _error(predict(evals[rows]), vertices[rows].astype(np.float64))
        if "test" in ds.split_names and fold is None:
            sets["test"] = sets["full"]
    to_paper = length_unit_metres(dm.length_unit) ** 2 / 1e-5
    commit, dirty = git_state(ROOT)
    info = dm.fold_info or {}
    common = {
        "run_id": uuid.uuid4().hex[:12],
        "finished_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "commit": commit, "dirty": str(dirty).lower(), "task_name": "cv_ridge",
        "overrides": f"cv_ridge data={path.name} ridge_weight={best:g}·N",
        "fold": "" if fold is None else fold,
        "test_identity": info.get("test_identity", ""),
        "val_identity": info.get("val_identity", ""), "seed": "", "data_seed": "",
        "epochs": "0", "tested_ckpt": "", "train_s": "", "wall_s": "",
        "run_dir": "",
    }  # fmt: skip
    return [
        {**common, "metric": "ridge_cv", "resolution": s, "value": repr(v * to_paper),
         "unit": "1e-5 m2"}
        for s, v in sets.items()
    ]  # fmt: skip


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--folds", type=int, nargs="*", default=None)
    parser.add_argument("--k", type=int, default=30)
    args = parser.parse_args(argv)
    rows = []
    for fold in args.folds if args.folds else [None]:
        rows += fold_rows(args.data, fold, args.k)
    append_records(args.out, rows)
    for r in rows:
        print(r["fold"], r["resolution"], f"{float(r['value']):.4f}", r["overrides"])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
