"""Shape from spectrum in and out of the training distribution, with the decoder's own limit.

For each evaluation set S (the ``test`` split and every out-of-distribution split of the
file, e.g. ``ood_identity`` and ``ood_expression`` from ``data_prep/ict_facekit.py``) the
mean over S of the per-shape error ``(1/n) Σ_v ‖x̂_v − x_v‖²`` (the paper's Table-1 error,
in the data's squared length unit) of four predictions:

* ``model``       — D(π(λ)), shape from spectrum;
* ``autoencoder`` — D(E(X)), the decoder fed the true shape: the best the latent space can
  do, so ``model − autoencoder`` is what π loses and ``autoencoder`` what D loses;
* ``nn_spectrum`` — the training shape whose spectrum is nearest to λ;
* ``mean_shape``  — the mean training shape (the error of knowing nothing);
* ``ridge``       — ridge regression λ → X with the weight chosen on the validation split
  (:func:`~spec2shape.evaluation.baselines.select_ridge`; only with a validation split).

:class:`DistributionShiftTable` computes it in ``trainer.test`` (``src/eval.py``) and writes
``evaluation/distribution_shift.{csv,md,json}``; :func:`aggregate_shift_tables` merges the
CSVs of several seeds per latent choice into mean ± std tables (``src/shift_report.py``).
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pytorch_lightning as pl
import torch

from spec2shape.errors import InputError
from spec2shape.evaluation.baselines import ShapeFromSpectrumBaselines, nearest_neighbor_spectrum
from spec2shape.evaluation.metrics import per_shape_squared_error
from spec2shape.evaluation.tables import read_results_csv, write_table

__all__ = ["DistributionShiftTable", "METHODS", "aggregate_shift_tables", "shift_errors"]

log = logging.getLogger(__name__)

METHODS = ("model", "autoencoder", "nn_spectrum", "mean_shape", "ridge")
LABELS = {
    "model": "D(π(λ))",
    "autoencoder": "D(E(X))",
    "nn_spectrum": "NN (spectrum)",
    "mean_shape": "mean shape",
    "ridge": "ridge λ → X",
}
RESULTS = "distribution_shift"


def _chunks(fn, x: torch.Tensor, size: int = 256) -> torch.Tensor:
    with torch.no_grad():
        return torch.cat([fn(x[i : i + size]) for i in range(0, len(x), size)])


def shift_errors(model, shapes, evals, train_shapes, train_evals, ridge=None) -> dict[str, float]:
    """Mean per-shape squared vertex error of the predictions on one set.

    Parameters
    ----------
    model : SpectralAutoencoder
        In eval mode.
    shapes : array_like, shape (N, n, d)
        Ground-truth vertices of the set.
    evals : array_like, shape (N, k)
        Their eigenvalues λ1..λk.
    train_shapes : array_like, shape (N_train, n, d)
    train_evals : array_like, shape (N_train, k)
    ridge : RidgeShapeFromSpectrum, optional
        Adds the ``ridge`` row.

    Returns
    -------
    dict
        ``model``, ``autoencoder``, ``nn_spectrum``, ``mean_shape`` (and ``ridge``) → mean
        error.
    """
    x = torch.as_tensor(np.asarray(shapes), dtype=torch.float64)
    lam = torch.as_tensor(np.asarray(evals), dtype=torch.float32)
    train = torch.as_tensor(np.asarray(train_shapes), dtype=torch.float64)
    preds = {
        "model": _chunks(model.shape_from_spectrum, lam),
        "autoencoder": _chunks(model, x.float()),
        "nn_spectrum": train[nearest_neighbor_spectrum(train_evals, np.asarray(evals, np.float64))],
        "mean_shape": train.mean(dim=0).expand_as(x),
    }
    if ridge is not None:
        preds["ridge"] = torch.as_tensor(ridge.predict(np.asarray(evals, np.float64)))
    return {
        name: float(per_shape_squared_error(p.double().cpu(), x).mean())
        for name, p in preds.items()
    }


class DistributionShiftTable(pl.Callback):
    """D(π(λ)), D(E(X)), NN, mean-shape and ridge errors on the test and OOD splits (mesh
    mode).

    Parameters
    ----------
    splits : sequence of str, optional
        Splits to evaluate; default ``test`` and every split named ``ood_*`` in the file.
    output_dir : path, optional
        Defaults to ``trainer.default_root_dir``.

    Writes ``<output_dir>/evaluation/distribution_shift.csv`` (rows = methods, columns =
    sets, raw errors), ``.md`` (the table in the data's squared unit) and ``.json``
    (shapes per set, unit, k, latent). Logs ``test/shift/<set>/<method>``.
    """

    def __init__(self, splits: Sequence[str] | None = None, output_dir=None):
        super().__init__()
        self.splits = None if splits is None else list(splits)
        self.output_dir = output_dir
        self.results: dict[str, dict[str, float]] = {}

    def _sets(self, names: Sequence[str]) -> list[str]:
        if self.splits is None:
            return [s for s in names if s == "test" or s.startswith("ood_")]
        missing = sorted(set(self.splits) - set(names))
        if missing:
            raise InputError(
                f"DistributionShiftTable: splits {missing} are not in the dataset (it has "
                f"{list(names)}); prepare them (data_prep/ict_facekit.py --ood-identities / "
                "--ood-expression-identities) or drop them from callbacks.*.splits."
            )
        return list(self.splits)

    def on_test_epoch_end(self, trainer, pl_module) -> None:
        from spec2shape.data.store import open_dataset

        if not trainer.is_global_zero:
            return
        dm = getattr(trainer, "datamodule", None)
        if dm is None or not hasattr(dm, "train_shapes"):
            raise InputError(
                "DistributionShiftTable needs a SpectralDataModule attached to the trainer."
            )
        if getattr(dm, "mode", "mesh") != "mesh":
            log.info("DistributionShiftTable: point-cloud mode has no vertex targets; skipped")
            return
        with open_dataset(dm.path) as ds:
            sets = self._sets(ds.split_names)
            vertices = ds.load_vertices()
            evals = ds.evals_for(dm.k)
            rows = {s: ds.split_indices(s) for s in sets}
        train_shapes, train_evals = dm.train_shapes(), dm.train_evals()
        ridge = ShapeFromSpectrumBaselines.from_datamodule(dm).ridge
        unit = dm.length_unit  # the file's (legacy files: its "units" attribute, else metres)
        was_training = pl_module.training
        pl_module.eval()
        results = {
            s: shift_errors(pl_module, vertices[r], evals[r], train_shapes, train_evals, ridge)
            for s, r in rows.items()
            if len(r)
        }
        pl_module.train(was_training)
        self.results = results
        for s, values in results.items():
            for method, v in values.items():
                pl_module.log(f"test/shift/{s}/{method}", v, rank_zero_only=True)
        base = Path(self.output_dir) if self.output_dir else Path(trainer.default_root_dir)
        out = base / "evaluation"
        out.mkdir(parents=True, exist_ok=True)
        by_method = {
            m: {s: results[s][m] for s in results}
            for m in METHODS
            if all(m in r for r in results.values())
        }
        write_table(out / f"{RESULTS}.csv", list(results), by_method)
        hp = pl_module.hparams
        meta = {
            "sets": {s: int(len(rows[s])) for s in results},
            "length_unit": unit,  # the errors are in length_unit²
            "k": int(hp.k),
            "latent": _latent_name(hp),
            "latent_dim": int(hp.get("latent_dim", 0)),
        }
        (out / f"{RESULTS}.json").write_text(json.dumps(meta, indent=2))
        (out / f"{RESULTS}.md").write_text(
            f"Mean per-vertex squared error ({unit}²), latent {meta['latent']}\n\n"
            + _markdown(
                list(results),
                {m: {s: (v, None) for s, v in r.items()} for m, r in by_method.items()},
                meta["sets"],
            )
            + "\n"
        )
        log.info("distribution-shift table written to %s", out / f"{RESULTS}.md")


def _latent_name(hp: Mapping) -> str:
    """``autoencoder`` (learnt), ``pca`` or ``stored`` (the decoder's linear basis)."""
    decoder = hp.get("decoder") or {}
    return str(decoder.get("basis", "autoencoder")) if isinstance(decoder, Mapping) else "?"


def _fmt(mean: float, std: float | None) -> str:
    if mean is None or math.isnan(mean):
        return "–"
    return f"{mean:.4f}" if std is None else f"{mean:.4f} ± {std:.4f}"


def _markdown(sets, rows: Mapping[str, Mapping[str, tuple]], counts=None) -> str:
    head = "| method | " + " | ".join(
        f"{s} ({counts[s]})" if counts and s in counts else s for s in sets
    )
    lines = [head + " |", "|---|" + "---:|" * len(sets)]
    for name, cells in rows.items():
        label = LABELS.get(name.split(" / ")[-1], name)
        prefix = name.rsplit(" / ", 1)[0] + " / " if " / " in name else ""
        lines.append(
            f"| {prefix}{label} | "
            + " | ".join(_fmt(*cells.get(s, (math.nan, None))) for s in sets)
            + " |"
        )
    return "\n".join(lines)


def aggregate_shift_tables(
    groups: Mapping[str, Sequence[str | os.PathLike]],
) -> tuple[list[str], dict[str, dict[str, tuple[float, float, int]]], str]:
    """Mean ± std over runs (seeds) of the ``distribution_shift.csv`` of each group.

    Parameters
    ----------
    groups : mapping
        Label (e.g. ``"PCA latent"``) → run or eval directories (the CSV is searched below
        each).

    Returns
    -------
    sets : list of str
    rows : dict
        ``"<label> / <method>"`` → {set → (mean, std over runs (ddof=1), runs)}.
    markdown : str
        The table, ``mean ± std`` per cell.
    """
    sets: list[str] = []
    rows: dict[str, dict[str, tuple[float, float, int]]] = {}
    for label, dirs in groups.items():
        tables = []
        for d in dirs:
            found = sorted(Path(d).rglob(f"{RESULTS}.csv")) if Path(d).is_dir() else [Path(d)]
            if not found or not found[0].is_file():
                raise InputError(
                    f"{d}: no {RESULTS}.csv below it; run `python src/eval.py ckpt_path=...` "
                    "with the DistributionShiftTable callback (callbacks=evaluation) first."
                )
            if len(found) > 1:
                raise InputError(f"{d}: several {RESULTS}.csv below it ({found}); pass one.")
            cols, table = read_results_csv(found[0])
            sets += [c for c in cols if c not in sets]
            tables.append(table)
        for method in METHODS:
            cells = {}
            for s in sets:
                vals = [t[method][s] for t in tables if method in t and s in t[method]]
                if vals:
                    std = float(np.std(vals, ddof=1)) if len(vals) > 1 else math.nan
                    cells[s] = (float(np.mean(vals)), std, len(vals))
            rows[f"{label} / {method}"] = cells
    md = _markdown(sets, {n: {s: (m, sd) for s, (m, sd, _) in c.items()} for n, c in rows.items()})
    return sets, rows, md
