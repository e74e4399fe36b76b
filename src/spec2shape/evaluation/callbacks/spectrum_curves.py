"""Fig. 11: cumulative relative eigenvalue error of spectra estimated from point clouds —
ρ(E(X)), NN in latent space and the axiomatic point-cloud Laplacians (Belkin et al. 2009;
local triangulation) — as a callback, with its plot.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pytorch_lightning as pl
import torch

from spec2shape.errors import InputError
from spec2shape.evaluation.baselines import nearest_neighbor_latent
from spec2shape.evaluation.callbacks.common import (
    attached_datamodule,
    has_rho,
    in_chunks,
    results_dir,
    tensorboard_writer,
)
from spec2shape.evaluation.metrics import (
    cumulative_spectrum_error,
)

log = logging.getLogger(__name__)


class SpectrumEstimationCurves(pl.Callback):
    """Fig. 11 of the paper: spectra estimated from point clouds, cumulative error curves.

    Test sets (each over the same ``max_shapes`` test shapes, evenly spaced over the test
    split): ``vertex_subset`` — a fixed subset of each test mesh's vertices (the file's
    ``point_index`` points, the paper's protocol; a 20 % subset from ``seed`` when the file
    has none); ``resampled`` — non-uniform surface samples (the file's ``points`` when they
    are not vertices, else drawn here with a density varying smoothly over the surface).
    Ground truth: the file's cubic-FEM λ1..λk of the mesh.

    Methods: ``ours`` = ρ(E(X)); ``nn_latent`` = spectrum of the training shape whose E is
    nearest to E(X); ``belkin`` and ``local_triangulation`` =
    :func:`spec2shape.spectral.point_cloud_spectrum`.

    What X is for the learnt methods. A PointNet model (datamodule ``mode="points"``) encodes
    the point cloud itself, and the training latents are E of the training point clouds. A
    mesh-MLP model (``mode="mesh"``) cannot take an unordered cloud: it encodes the test mesh's
    vertices in correspondence (and the training meshes for NN), so its rows are the same for
    every test set — a reference for what the learnt spectrum map achieves, not a point-cloud
    estimate. Models without ρ get no ``ours`` row.

    Writes ``<output_dir>/evaluation/spectrum_curves.csv`` (columns ``test_set, method, i,
    cumulative_error``; ``i`` = 1..k), ``spectrum_curves_summary.csv`` (mean total error per
    test set and method), ``spectrum_curves.png`` (one panel per test set) and logs the figure
    to TensorBoard.

    Parameters
    ----------
    max_shapes : int
        Test shapes used (the axiomatic methods cost an eigen-solve per cloud).
    methods : sequence of str
        Any of ``ours``, ``nn_latent``, ``belkin``, ``local_triangulation``.
    output_dir : path, optional
        Defaults to ``trainer.default_root_dir``.
    seed : int
        Seed of the fallback vertex subset and of the non-uniform samples.
    """

    METHODS = ("ours", "nn_latent", "belkin", "local_triangulation")

    def __init__(
        self,
        max_shapes: int = 20,
        methods: Sequence[str] = METHODS,
        output_dir: str | os.PathLike | None = None,
        seed: int = 0,
    ):
        super().__init__()
        unknown = sorted(set(methods) - set(self.METHODS))
        if unknown or max_shapes < 1:
            raise InputError(
                f"SpectrumEstimationCurves: methods must be among {self.METHODS} (got unknown "
                f"{unknown}) and max_shapes >= 1 (got {max_shapes})."
            )
        self.max_shapes = int(max_shapes)
        self.methods = tuple(methods)
        self.output_dir = output_dir
        self.seed = int(seed)
        self.curves: dict[tuple[str, str], np.ndarray] = {}
        self.written: dict[str, Path] = {}

    def _test_sets(self, dm, rows: np.ndarray):
        """Point-cloud test sets, test-mesh vertices and ground-truth λ for file ``rows``.

        ``vertex_subset``: the file's ``points`` when they are vertices (``point_index``
        stored), else a 20 % vertex subset drawn from ``seed``. ``resampled``: the file's
        ``points`` when they are surface samples (no ``point_index``), else non-uniform
        surface samples (:func:`~spec2shape.geometry.sampling.sample_surface_nonuniform`,
        as many points as the vertex subset, seed ``seed + row``); 3-D meshes only.

        Returns
        -------
        sets : dict
            Test-set name → list of (p, d) float64 clouds, one per row.
        verts : list of ndarray
            (n, d) float64 vertices of each row's mesh.
        gt : ndarray, float64, shape (len(rows), k)
        """
        from spec2shape.data.store import open_dataset
        from spec2shape.geometry.sampling import sample_surface_nonuniform, vertex_subset

        sets: dict[str, list[np.ndarray]] = {}
        with open_dataset(dm.path) as ds:
            verts = [np.asarray(ds.vertices(int(r)), dtype=np.float64) for r in rows]
            index, points = ds.point_index, ds.points
            if index is None:
                subsets = [vertex_subset(len(v), 0.2, seed=self.seed) for v in verts]
            elif index.ndim == 1:
                subsets = [index] * len(rows)
            else:
                subsets = [index[int(r)] for r in rows]
            sets["vertex_subset"] = [v[i] for v, i in zip(verts, subsets, strict=True)]
            if points is not None and index is None:
                sets["resampled"] = [np.asarray(points[int(r)], dtype=np.float64) for r in rows]
            elif ds.dim == 3:
                sets["resampled"] = [
                    sample_surface_nonuniform(v, ds.faces(int(r)), len(i), seed=self.seed + int(r))[
                        0
                    ]
                    for v, r, i in zip(verts, rows, subsets, strict=True)
                ]
            gt = ds.evals_for(dm.k)[rows]
        return sets, verts, gt

    def on_test_epoch_end(self, trainer, pl_module) -> None:
        if not trainer.is_global_zero:
            return
        dm = attached_datamodule(trainer, "SpectrumEstimationCurves")
        test_rows = dm.split_indices("test")
        pick = np.unique(
            np.linspace(0, len(test_rows) - 1, min(self.max_shapes, len(test_rows))).round()
        )
        rows = test_rows[pick.astype(np.int64)]
        sets, verts, gt = self._test_sets(dm, rows)
        gt_t = torch.as_tensor(gt, dtype=torch.float64)
        mesh_model = getattr(dm, "mode", "mesh") == "mesh"
        methods = list(self.methods)
        if "ours" in methods and not has_rho(pl_module):
            log.info("model has no rho: SpectrumEstimationCurves skips 'ours'")
            methods.remove("ours")
        train_latents = None
        if "nn_latent" in methods:
            train_latents = (
                in_chunks(pl_module.encode, torch.as_tensor(dm.train_shapes()), 256).double().cpu()
            )
            train_evals = torch.as_tensor(dm.train_evals(), dtype=torch.float64)
        curves: dict[tuple[str, str], np.ndarray] = {}
        for set_name, clouds in sets.items():
            learnt_inputs = (
                torch.as_tensor(np.stack(verts))
                if mesh_model
                else [torch.as_tensor(c) for c in clouds]
            )
            for method in methods:
                if method in ("ours", "nn_latent"):
                    with torch.no_grad():
                        if mesh_model:
                            z = pl_module.encode(learnt_inputs)
                        else:  # clouds may differ in size: one at a time
                            z = torch.cat([pl_module.encode(c[None]) for c in learnt_inputs])
                        if method == "ours":
                            est = pl_module.latent_to_spectrum(z).double().cpu()
                        else:
                            est = train_evals[nearest_neighbor_latent(train_latents, z.cpu())]
                else:
                    from spec2shape.spectral import point_cloud_spectrum

                    try:
                        est = torch.as_tensor(
                            np.stack(
                                [point_cloud_spectrum(c, k=dm.k, method=method) for c in clouds]
                            )
                        )
                    except ValueError as err:  # e.g. too few points for the method
                        log.warning("%s on %s skipped: %s", method, set_name, err)
                        continue
                curves[set_name, method] = cumulative_spectrum_error(est, gt_t).numpy()
        self.curves = curves
        for (set_name, method), curve in curves.items():
            pl_module.log(
                f"test/spectrum_error/{set_name}/{method}", float(curve[-1]), rank_zero_only=True
            )
        self._write(trainer, curves, len(rows))

    def _write(self, trainer, curves, n_shapes: int) -> None:
        import csv

        out = results_dir(trainer, self.output_dir, "evaluation")
        with open(out / "spectrum_curves.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["test_set", "method", "i", "cumulative_error"])
            for (set_name, method), curve in curves.items():
                for i, c in enumerate(curve, start=1):
                    w.writerow([set_name, method, i, repr(float(c))])
        with open(out / "spectrum_curves_summary.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["test_set", "method", "n_shapes", "mean_total_error"])
            for (set_name, method), curve in curves.items():
                w.writerow([set_name, method, n_shapes, repr(float(curve[-1]))])
        fig = plot_cumulative_curves(curves, n_shapes)
        fig.savefig(out / "spectrum_curves.png", dpi=150)
        writer = tensorboard_writer(trainer)
        if writer is not None:
            writer.add_figure("test/spectrum_curves", fig, global_step=0)
        import matplotlib.pyplot as plt

        plt.close(fig)
        self.written = {
            "csv": out / "spectrum_curves.csv",
            "png": out / "spectrum_curves.png",
            "summary": out / "spectrum_curves_summary.csv",
        }
        log.info("spectrum estimation curves written to %s", out / "spectrum_curves.png")


_METHOD_LABELS = {
    "ours": "ours ρ(E(X))",
    "nn_latent": "NN (latent)",
    "belkin": "Belkin et al. 2009",
    "local_triangulation": "local triangulation",
}


def plot_cumulative_curves(curves: Mapping[tuple[str, str], np.ndarray], n_shapes: int):
    """One panel per test set, one line per method; legend = mean total error.

    Parameters
    ----------
    curves : mapping
        ``(test_set, method)`` → (k,) mean cumulative relative error.
    n_shapes : int
        Shapes averaged (shown in the titles).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    sets = list(dict.fromkeys(s for s, _ in curves))
    fig, axes = plt.subplots(1, len(sets), figsize=(5.5 * len(sets), 4.2), squeeze=False)
    for ax, set_name in zip(axes[0], sets, strict=True):
        for (s, method), curve in curves.items():
            if s != set_name:
                continue
            i = np.arange(1, len(curve) + 1)
            ax.plot(i, curve, label=f"{_METHOD_LABELS.get(method, method)}: {curve[-1]:.3g}")
        ax.set_xlabel("eigenvalue index i")
        ax.set_ylabel("cumulative relative error")
        ax.set_title(f"{set_name.replace('_', ' ')} ({n_shapes} test shapes)")
        ax.grid(alpha=0.3)
        ax.legend(title="mean total error")
    fig.tight_layout()
    return fig
