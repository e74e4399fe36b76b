"""Table 1: shape-from-spectrum error of ``D(π(λ))`` and of the baselines (nearest neighbour
by spectrum, ridge regression λ → X, the training mean shape), at full resolution and for
every resolution variant of the dataset (super-resolution protocol: the input is the spectrum
of the decimated mesh, the target the full-resolution ground truth of
``variant.source_index``).
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytorch_lightning as pl
import torch

from spec2shape.data.batch import batch_shapes
from spec2shape.errors import InputError
from spec2shape.evaluation.baselines import (
    INDEPENDENT_CLOUD_SEED,
    ShapeFromSpectrumBaselines,
)
from spec2shape.evaluation.callbacks.common import (
    FULL,
    attached_datamodule,
    has_rho,
    results_dir,
    tensorboard_writer,
    to_3d,
)
from spec2shape.evaluation.metrics import (
    ChamferShapeError,
    ShapeFromSpectrumError,
)
from spec2shape.evaluation.tables import (
    RESULTS_CSV,
    RESULTS_JSON,
    choose_scale,
    find_results_csv,
    format_markdown_table,
    read_results_csv,
    resolution_columns,
    write_table,
)

log = logging.getLogger(__name__)

# Rows of ShapeFromSpectrumTable: the model and its baselines (sampling_floor: points mode).
BASELINE_ROWS = ("model", "nn_spectrum", "ridge", "mean_shape", "sampling_floor")
__all__ = ["BASELINE_ROWS", "INDEPENDENT_CLOUD_SEED", "ShapeFromSpectrumTable"]


class ShapeFromSpectrumTable(pl.Callback):
    """Table 1 of the paper for the model under test.

    Rows: ``model`` (this model's ``D(π(λ))``), ``nn_spectrum`` (the training shape whose
    spectrum is nearest to λ, Euclidean), ``ridge`` (ridge regression λ → X fitted on the
    training split, weight chosen on the validation split:
    :func:`~spec2shape.evaluation.baselines.select_ridge`; absent without a val split),
    ``mean_shape`` (the training mean shape), in points mode ``sampling_floor`` (each test
    shape answered by itself, seen through another vertex cloud: the Chamfer error of a
    perfect shape) and one row per entry of ``extra_results``. The baselines are
    :class:`~spec2shape.evaluation.baselines.ShapeFromSpectrumBaselines`: in points mode with
    meshes in vertex correspondence they answer with clouds drawn independently of the
    test clouds (one fixed vertex subset of the same size, seed ``INDEPENDENT_CLOUD_SEED``
    and the datamodule's): answering with the test clouds' own subset would score them
    below the sampling floor the decoder cannot escape. Columns:
    ``full`` (test split, input = its own spectrum) and every variant of the datamodule
    (input = the variant's spectrum, target = full-resolution test shape ``source_index``).

    Writes to ``<output_dir>/evaluation/``: ``shape_from_spectrum.csv`` (raw errors),
    ``shape_from_spectrum.md`` (×1e-5, as the paper prints), ``shape_from_spectrum.json``
    (k, use_rho, shapes per column, which model), and ``meshes/<column>_<row>_{target,ours,
    nn}.ply`` for the first ``n_meshes`` test shapes; the ridge weight and its validation
    curve go into the JSON. Logs every value as
    ``test/sfs_table/<column>/<row>`` and the Markdown table as TensorBoard text.

    Parameters
    ----------
    n_meshes : int
        Test shapes saved as PLY per column (mesh mode only; 0 disables).
    extra_results : mapping, optional
        Row label → run directory (or its ``shape_from_spectrum.csv``) of another run whose
        ``model`` row is added, e.g. ``{"Ours without ρ": "outputs/no_rho"}``; or row label
        → {column → raw error} for an external baseline.
    output_dir : path, optional
        Defaults to ``trainer.default_root_dir`` (the Hydra run directory in our configs).
    chunk_size : int
        Spectra per forward pass for the variants.

    Notes
    -----
    Metrics are torchmetrics states reduced over processes; the variants are evaluated on
    each process for the test shapes that process saw, so DDP gives the same numbers
    (up to the sampler's padding duplicates). In points mode the target is the batch's
    ``points`` and the error is the symmetric Chamfer distance (:class:`ChamferShapeError`):
    a point-cloud decoder's output has no vertex order.
    """

    def __init__(
        self,
        n_meshes: int = 3,
        extra_results: Mapping[str, str | Mapping[str, float]] | None = None,
        output_dir: str | os.PathLike | None = None,
        chunk_size: int = 256,
    ):
        super().__init__()
        if n_meshes < 0 or chunk_size < 1:
            raise InputError(
                f"ShapeFromSpectrumTable: n_meshes must be >= 0 and chunk_size >= 1, got "
                f"{n_meshes} and {chunk_size}."
            )
        self.n_meshes = int(n_meshes)
        self.extra_results = dict(extra_results or {})
        self.output_dir = output_dir
        self.chunk_size = int(chunk_size)
        self.results: dict[str, dict[str, float]] = {}
        self.written: dict[str, Path] = {}

    # -- state --------------------------------------------------------------------------------
    def on_test_epoch_start(self, trainer, pl_module) -> None:
        dm = attached_datamodule(trainer, "ShapeFromSpectrumTable")
        self._dm = dm
        self._variants = dm.variants
        # Meshes in correspondence: the paper's squared vertex distance; point clouds: the
        # decoder's points have no order, so the symmetric Chamfer distance.
        self._points = getattr(dm, "mode", "mesh") == "points"
        self._metric_class = ChamferShapeError if self._points else ShapeFromSpectrumError
        self._columns = resolution_columns(self._variants)
        device = pl_module.device
        self._baselines = ShapeFromSpectrumBaselines.from_datamodule(dm)
        self._cloud_index = self._baselines.cloud_index
        self._ridge = self._baselines.ridge
        self._n_train = len(self._baselines.train_evals)
        self._rows = tuple(
            r
            for r in BASELINE_ROWS
            if (r != "ridge" or self._ridge is not None)
            and (r != "sampling_floor" or self._cloud_index is not None)
        )
        self._metrics = {
            (col, row): self._metric_class().to(device)
            for col in self._columns
            for row in self._rows
        }
        needed = set()
        for v in self._variants.values():
            needed.update(int(i) for i in v.source_index)
        self._needed = needed
        self._targets: dict[int, torch.Tensor] = {}
        self._examples: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []

    def _floor(self, rows) -> torch.Tensor:
        """The sampling floor's "prediction" of file ``rows``: the test shape itself, seen
        through the independent vertex cloud."""
        return torch.as_tensor(self._dm.file_vertices(rows)[:, self._cloud_index])

    def _predict(self, pl_module, evals: torch.Tensor) -> dict[str, torch.Tensor]:
        """Row → predictions for a block of spectra, on the module's device."""
        with torch.no_grad():
            ours = pl_module.shape_from_spectrum(evals)
        like = {"device": ours.device, "dtype": ours.dtype}
        answers = self._baselines.predict(evals)
        return {"model": ours, **{row: x.to(**like) for row, x in answers.items()}}

    def on_test_batch_end(self, trainer, pl_module, outputs, batch, batch_idx, dataloader_idx=0):
        x = batch_shapes(batch)[0]
        preds = self._predict(pl_module, batch["evals"])
        if "sampling_floor" in self._rows:
            preds["sampling_floor"] = self._floor(batch["index"].cpu().numpy()).to(x)
        for row in self._rows:
            self._metrics[FULL, row].update(preds[row], x)
        for j, row in enumerate(batch["index"].tolist()):
            if row in self._needed:
                self._targets[row] = x[j].detach().cpu()
            if len(self._examples) < self.n_meshes:
                self._examples.append(
                    (
                        row,
                        x[j].cpu().numpy(),
                        preds["model"][j].cpu().numpy(),
                        preds["nn_spectrum"][j].cpu().numpy(),
                    )
                )

    def on_test_epoch_end(self, trainer, pl_module) -> None:
        examples: dict[str, list] = {FULL: self._examples}
        expected = {}
        for name, variant in self._variants.items():
            rows = [j for j, s in enumerate(variant.source_index) if int(s) in self._targets]
            expected[name] = len(variant.source_index)
            if not rows:
                continue
            evals = torch.as_tensor(variant.evals[rows], dtype=torch.float32)
            target = torch.stack([self._targets[int(variant.source_index[j])] for j in rows])
            blocks = [
                self._predict(pl_module, evals[i : i + self.chunk_size])
                for i in range(0, len(rows), self.chunk_size)
            ]
            preds = {row: torch.cat([b[row] for b in blocks]) for row in blocks[0]}
            if "sampling_floor" in self._rows:
                floor = self._floor(variant.source_index[rows])
                preds["sampling_floor"] = floor.to(preds["model"])
            ours_t, nn_t = preds["model"], preds["nn_spectrum"]
            target = target.to(ours_t.device)
            for row in self._rows:
                self._metrics[name, row].update(preds[row], target)
            examples[name] = [
                (
                    int(variant.source_index[j]),
                    target[m].cpu().numpy(),
                    ours_t[m].cpu().numpy(),
                    nn_t[m].cpu().numpy(),
                )
                for m, j in enumerate(rows[: self.n_meshes])
            ]
        # sync_context() sums the states over processes: every rank must enter it.
        results: dict[str, dict[str, float]] = {row: {} for row in self._rows}
        counts: dict[str, int] = {}
        for (col, row), metric in self._metrics.items():
            with metric.sync_context():
                n = int(metric.count)
                results[row][col] = float(metric.total / n) if n else math.nan
            counts[col] = n
        for name, n_exp in expected.items():
            if counts[name] < n_exp:
                log.warning(
                    "variant %r: %d of its %d shapes have a source shape outside the test "
                    "split and were not evaluated.",
                    name,
                    n_exp - counts[name],
                    n_exp,
                )
        for label, extra in self.extra_results.items():
            results[label] = (
                dict(extra)
                if isinstance(extra, Mapping)
                else read_results_csv(find_results_csv(extra))[1]["model"]
            )
        self.results = results
        for col in self._columns:
            for row in self._rows:
                if not math.isnan(results[row][col]):
                    pl_module.log(
                        f"test/sfs_table/{col}/{row}", results[row][col], rank_zero_only=True
                    )
        if trainer.is_global_zero:
            self._write(trainer, pl_module, results, counts, examples)
        del self._targets, self._baselines

    # -- output -------------------------------------------------------------------------------
    def _write(self, trainer, pl_module, results, counts, examples) -> None:
        out = results_dir(trainer, self.output_dir, "evaluation")
        hp = pl_module.hparams
        k = int(hp.k)  # the model's k, as Run.k
        use_rho = bool(hp.get("use_rho", has_rho(pl_module)))
        labels = {
            "model": f"Ours{'' if use_rho else ' without ρ'} (k={k})",
            "nn_spectrum": "NN (spectrum)",
            "ridge": "ridge regression λ → X",
            "mean_shape": "training mean shape",
            "sampling_floor": "sampling floor (same shape, independent cloud)",
        }
        csv_path = out / RESULTS_CSV
        write_table(csv_path, self._columns, results)
        unit = getattr(self._dm, "length_unit", None) or "data units"
        scale = choose_scale(v for r in results.values() for v in r.values())
        scale_label = "" if scale == 1 else f"×1e{-round(math.log10(scale))} "
        md = (
            f"Shape-from-spectrum error, {scale_label}{unit}² (mean over test shapes of the "
            + (
                "symmetric Chamfer distance, squared nearest-neighbour distances, "
                if self._points
                else "mean squared vertex distance "
            )
            + "to the full-resolution ground truth); shapes per column: "
            + ", ".join(f"{c}: {counts[c]}" for c in self._columns)
            + "\n\n"
            + format_markdown_table(
                self._columns, {labels.get(r, r): v for r, v in results.items()}, scale=scale
            )
            + "\n"
        )
        (out / "shape_from_spectrum.md").write_text(md)
        meta = {
            "k": k,
            "use_rho": use_rho,
            "columns": self._columns,
            "n_shapes": counts,
            "model_class": f"{type(pl_module).__module__}.{type(pl_module).__qualname__}",
            "dataset": str(getattr(self._dm, "path", "")),
            # The errors of the CSV are in length_unit² (report.py converts them to m²).
            "length_unit": getattr(self._dm, "length_unit", None),
            "mode": getattr(self._dm, "mode", None),
            "ckpt_path": getattr(trainer, "ckpt_path", None),
            "ridge": None
            if self._ridge is None
            else {
                "weight": self._ridge.weight,
                "n_train": self._n_train,
                "val_error_by_relative_weight": {
                    repr(w): e for w, e in self._ridge.val_errors.items()
                },
            },
        }
        (out / RESULTS_JSON).write_text(json.dumps(meta, indent=2))
        self.written = {
            "csv": csv_path,
            "md": out / "shape_from_spectrum.md",
            "json": out / RESULTS_JSON,
        }
        writer = tensorboard_writer(trainer)
        if writer is not None:
            writer.add_text("test/shape_from_spectrum_table", md, global_step=0)
        self._save_meshes(out, examples)
        log.info("shape-from-spectrum table written to %s\n%s", csv_path, md)

    def _save_meshes(self, out: Path, examples: Mapping[str, list]) -> None:
        faces = getattr(self._dm, "faces", None)
        if self.n_meshes == 0 or faces is None or getattr(self._dm, "mode", "mesh") != "mesh":
            return
        from spec2shape.geometry.io import save_mesh

        mesh_dir = out / "meshes"
        mesh_dir.mkdir(exist_ok=True)
        for col, items in examples.items():
            for row, target, ours, nn in items:
                for tag, verts in (("target", target), ("ours", ours), ("nn", nn)):
                    save_mesh(mesh_dir / f"{col}_{row}_{tag}.ply", to_3d(verts), faces)
