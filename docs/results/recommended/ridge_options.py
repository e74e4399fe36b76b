"""The choice of π's ridge-part options on validation data, as a record CSV.

    python docs/results/recommended/ridge_options.py DATA.h5 OUT.csv [--folds 0 1 2 3 4 5]
        [--components N]

The recommended model with its residual off is deterministic: the ridge map of t(λ) onto the
training shapes' PCA codes (``components.linear.pca_basis``, 30 components), fitted by
``components.ridge_map.RidgeResidualMap.fit_to_codes`` exactly as training does. This script
fits it under each option of ``model.pi`` tried while designing the preset —
``transform`` (inv_sqrt, log, none), ``remeshed_rows`` (the re-meshed training shapes'
spectra as extra rows, ``with_remeshed_rows``) and ``per_component`` (one CV weight per
code) — and decodes D(π(λ)) on the fold's **validation** subject (``val_*`` columns: what
the choice may look at) and on its test subject (``full``, ``res*``: reported, not used to
choose), the target always the full-resolution shape. One record per (fold, option, column)
in the ``record`` callback's format (``metric`` = ``ridge_part``, ×1e-5 m²; ``overrides``
names the option). No training, no randomness: one "run" per fold and option.
``--components N`` (≠ 30): the preset's option only, with N PCA components — whether the
latent's truncation limits the map (``overrides`` then ends in ``model.latent_dim=N``).
"""

from __future__ import annotations

import argparse
import itertools
import sys
import uuid
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "src"))

from spec2shape.data.datamodules import SpectralDataModule  # noqa: E402
from spec2shape.data.schema import length_unit_metres  # noqa: E402
from spec2shape.evaluation.callbacks.record import append_records, git_state  # noqa: E402
from spec2shape.models.components.linear import pca_basis  # noqa: E402
from spec2shape.models.components.ridge_map import (  # noqa: E402
    RidgeResidualMap,
    with_remeshed_rows,
)

DEFAULT_COMPONENTS = 30  # the preset's latent size (conf/model/pca.yaml: latent_dim = k = 30)
# (transform, remeshed_rows, per_component); the first is the preset's choice.
OPTIONS = (
    ("inv_sqrt", False, False),
    ("log", False, False),
    ("none", False, False),
    ("inv_sqrt", True, False),
    ("inv_sqrt", False, True),
)


def option_name(transform: str, remeshed: bool, per_component: bool) -> str:
    return (
        f"model.pi.transform={transform} model.pi.remeshed_rows={str(remeshed).lower()} "
        f"model.pi.per_component={str(per_component).lower()}"
    )


def _evaluation_sets(dm: SpectralDataModule) -> dict:
    """column -> (eigenvalues (Q, k), target shapes (Q, n, d)) for the validation and the
    test subject, at full resolution and every re-meshed variant."""
    sets = {}
    for split, prefix in (("val", "val_"), ("test", "")):
        x = dm.split_shapes(split).astype(np.float64)
        sets[f"{prefix}full"] = (dm.split_evals(split), x)
        for name, (lam, where) in dm.split_variant_evals(split).items():
            sets[prefix + name] = (lam, x[where])
    return sets


def fold_rows(path: Path, fold: int | None, k: int, n_components: int, out_csv: Path) -> list[dict]:
    dm = SpectralDataModule(path, k=k, fold=fold)
    dm.setup("fit")
    shapes = dm.train_shapes().astype(np.float64)
    mean, basis = pca_basis(shapes, n_components)
    codes = (shapes.reshape(len(shapes), -1) - mean) @ basis.T
    lam, groups = dm.train_evals(), dm.train_labels("identity")
    remeshed = dm.train_variant_evals()
    sets = _evaluation_sets(dm)
    to_paper = length_unit_metres(dm.length_unit) ** 2 / 1e-5
    commit, dirty = git_state(ROOT, ignore=out_csv)
    info = dm.fold_info or {}
    out = []
    options = OPTIONS if n_components == DEFAULT_COMPONENTS else OPTIONS[:1]
    latent = "" if n_components == DEFAULT_COMPONENTS else f" model.latent_dim={n_components}"
    for transform, use_remeshed, per_component in options:
        if use_remeshed and not len(remeshed[0]):
            continue  # no re-meshed training shape in this file: the same fit as without
        rows = with_remeshed_rows(lam, codes, groups, *remeshed) if use_remeshed else (
            lam, codes, groups)  # fmt: skip
        pi = RidgeResidualMap(k, n_components, transform=transform, residual=False,
                              per_component=per_component).double()  # fmt: skip
        pi.fit_to_codes(*rows)
        common = {
            "run_id": uuid.uuid4().hex[:12],
            "finished_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "commit": commit, "dirty": str(dirty).lower(), "task_name": "ridge_options",
            "overrides": f"ridge_options data={path.name} "
            + option_name(transform, use_remeshed, per_component)
            + latent,
            "fold": "" if fold is None else fold,
            "test_identity": info.get("test_identity", ""),
            "val_identity": info.get("val_identity", ""), "seed": "", "data_seed": "",
            "epochs": "0", "tested_ckpt": "", "train_s": "", "wall_s": "", "run_dir": "",
        }  # fmt: skip
        with torch.no_grad():
            for column, (evals, x) in sets.items():
                z = pi(torch.as_tensor(evals, dtype=torch.float64)).numpy()
                pred = (mean + z @ basis).reshape(x.shape)
                error = float(((pred - x) ** 2).sum(-1).mean(-1).mean()) * to_paper
                out.append({**common, "metric": "ridge_part", "resolution": column,
                            "value": repr(error), "unit": "1e-5 m2"})  # fmt: skip
    return out


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--folds", type=int, nargs="*", default=None)
    parser.add_argument("--k", type=int, default=30)
    parser.add_argument("--components", type=int, default=DEFAULT_COMPONENTS)
    args = parser.parse_args(argv)
    rows = []
    for fold in args.folds if args.folds else [None]:
        rows += fold_rows(args.data, fold, args.k, args.components, args.out)
    append_records(args.out, rows)
    for (fold, option), group in itertools.groupby(rows, key=lambda r: (r["fold"], r["overrides"])):
        cells = " ".join(f"{r['resolution']}:{float(r['value']):.2f}" for r in group)
        print(fold, option.split(" ", 2)[-1], cells)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
