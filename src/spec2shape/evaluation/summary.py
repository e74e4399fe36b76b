"""The headline test metrics of a run, printed with their units and a baseline beside them.

Used by both drivers that test a model (``training.train`` after fitting and ``src/eval.py``),
so a user reads the same lines, in the same units, whichever produced them. The baseline
beside ``test/sfs_error`` is Table 1's NN row: each test shape answered by the training shape
whose spectrum is nearest (:func:`spec2shape.evaluation.baselines.nearest_neighbor_spectrum`),
scored with the model's own reconstruction metric. With the Table-1 callback, its ridge
regression λ → X and training-mean-shape rows are printed beside ours too.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
import torch

from spec2shape.data.batch import batch_shapes
from spec2shape.evaluation.baselines import nearest_neighbor_spectrum

__all__ = ["test_summary", "nn_spectrum_test_error"]


def test_summary(metrics: Mapping[str, float], datamodule, model) -> str:
    """The headline test metrics with their units and the NN baseline beside them.

    ``test/sfs_error`` is in the data's units (length² for meshes and squared Chamfer,
    length for the unsquared Chamfer the PointNet model trains with); the Table-1 entries
    of :class:`~spec2shape.evaluation.callbacks.ShapeFromSpectrumTable` are length².
    """
    unit = getattr(datamodule, "length_unit", None) or "data unit"
    hp = model.hparams
    squared = hp.get("recon", "mse") == "mse" or hp.get("chamfer_squared", False)
    lines = ["test metrics:"]
    if "test/sfs_error" in metrics:
        lines.append(
            f"  shape from spectrum D(π(λ)): {metrics['test/sfs_error']:.4g} "
            f"{unit}{'²' if squared else ''}"
        )
    full = {
        row: metrics.get(f"test/sfs_table/full/{row}")
        for row in ("model", "nn_spectrum", "ridge", "mean_shape")
    }
    if full["model"] is not None and full["nn_spectrum"] is not None:
        names = {
            "model": "ours",
            "nn_spectrum": "NN (spectrum)",
            "ridge": "ridge λ → X",
            "mean_shape": "mean shape",
        }
        lines.append(
            "  Table 1, full resolution: "
            + ", ".join(
                f"{names[row]} {value:.4g} {unit}²"
                for row, value in full.items()
                if value is not None
            )
        )
        if full["ridge"] is not None:
            verdict = "beats" if full["model"] < full["ridge"] else "does NOT beat"
            lines.append(f"  ours {verdict} the linear map (ridge regression λ → X)")
    elif "test/sfs_error" in metrics:
        nn = nn_spectrum_test_error(datamodule, model)
        if nn is not None:
            lines.append(
                f"  NN baseline (training shape of the nearest spectrum), same metric: "
                f"{nn:.4g} {unit}{'²' if squared else ''}"
            )
    if "test/spectrum_error" in metrics:
        lines.append(
            f"  spectrum from shape ρ(E(X)): Σ_i |λ̂_i − λ_i| / λ_i = "
            f"{metrics['test/spectrum_error']:.4g} (unit-free)"
        )
    return "\n".join(lines)


def nn_spectrum_test_error(datamodule, model) -> float | None:
    """``test/sfs_error``'s metric for Table 1's NN row: each test shape answered by the
    training shape whose spectrum is nearest (``evaluation.baselines``); None without a
    test split or training shapes of the test shapes' kind."""
    try:
        train_x = torch.as_tensor(np.asarray(datamodule.train_shapes()), dtype=torch.float32)
        train_evals = np.asarray(datamodule.train_evals())
        loader = datamodule.test_dataloader()
    except (AttributeError, RuntimeError, ValueError):
        return None
    errors = []
    with torch.no_grad():
        for batch in loader if isinstance(loader, Iterable) else []:
            x, _ = batch_shapes(batch)
            if x.shape[-1] != train_x.shape[-1]:
                return None
            answer = train_x[nearest_neighbor_spectrum(train_evals, batch["evals"])]
            if model.hparams.get("recon", "mse") == "mse" and answer.shape != x.shape:
                return None
            errors.append(model.reconstruction_error(answer.to(x), x))
    return float(torch.cat(errors).mean()) if errors else None
