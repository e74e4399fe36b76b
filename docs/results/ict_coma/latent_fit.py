"""How well π predicts the latent code, per run: the part of D(π(λ))'s error that is π's.

    python docs/results/ict_coma/latent_fit.py <run dir | .ckpt> [<run dir | .ckpt> ...]

For each run (its ``checkpoints/last.ckpt``, the weights the tables test, or the checkpoint
file given, e.g. the 2,010-epoch pair's ``epoch_1999.ckpt``; its own dataset, as
``SPEC2SHAPE_DATA_DIR`` resolves it) and each of the train and test splits: the latent codes
z = E(X) of the split's shapes and π's predictions ẑ = π(λ1..λk) from their stored spectra,
and

    unexplained = mean_i ‖ẑ_i − z_i‖² / mean_i ‖z_i − z̄_train‖²

the fraction of the latent spread (around the *training* mean code) that π misses: 0 is a
perfect π, 1 is no better than always predicting the training mean code. Beside it the shape
errors of the same split (×1e-5 m², the paper's metric): D(E(X)) (the decoder's own error,
the floor of D(π(λ))), D(π(λ)), and D(z̄_train) (the decoded mean code). Latent norms are
in the model's own latent units, so only the ratio is compared across runs.

The ablation beside π: a *linear* π, ridge regression λ → z fitted on the training codes
(weight chosen on the validation codes, the same ``select_ridge`` as the λ → X baseline),
decoded by the same D: its unexplained fraction ("lin. unexpl.") and D(ridge(λ)). A linear
π that beats the MLP π locates the gap to ridge λ → X in π's training, not in D.
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

from spec2shape.data.schema import length_unit_metres
from spec2shape.evaluation.baselines import select_ridge
from spec2shape.runs import open_run


def _shape_error(pred: torch.Tensor, target: torch.Tensor) -> float:
    return float(((pred - target) ** 2).sum(-1).mean())


@torch.no_grad()
def latent_fit(run: Path) -> dict[str, dict[str, float]]:
    trained = open_run(run if run.suffix == ".ckpt" else run / "checkpoints" / "last.ckpt")
    model = trained.model.eval()
    dm = trained.datamodule("fit")
    scale = length_unit_metres(dm.length_unit) ** 2 / 1e-5  # data unit² → ×1e-5 m²
    splits = ("train", "val", "test")
    shapes = {s: torch.as_tensor(dm.split_shapes(s)) for s in splits}
    evals = {s: dm.split_evals(s) for s in splits}
    codes = {s: model.encode(shapes[s]) for s in splits}
    # ridge λ → z on (N, L, 1) "shapes": select_ridge's per-vertex error is then the latent MSE
    linear_pi = select_ridge(
        evals["train"],
        codes["train"][..., None].double().numpy(),
        evals["val"],
        codes["val"][..., None].double().numpy(),
    )
    z_mean = codes["train"].mean(0, keepdim=True)
    out = {}
    for split in ("train", "test"):
        x, lam, z = shapes[split], evals[split], codes[split]
        z_hat = model.spectrum_to_latent(torch.as_tensor(lam))
        z_lin = torch.as_tensor(linear_pi.predict(lam)[..., 0], dtype=z.dtype)
        spread = float(((z - z_mean) ** 2).sum(-1).mean())
        out[split] = {
            "unexplained": float(((z_hat - z) ** 2).sum(-1).mean()) / spread,
            "lin. unexpl.": float(((z_lin - z) ** 2).sum(-1).mean()) / spread,
            "D(E(X))": scale * _shape_error(model.decode(z), x),
            "D(π(λ))": scale * _shape_error(model.decode(z_hat), x),
            "D(ridge(λ))": scale * _shape_error(model.decode(z_lin), x),
            "D(z̄)": scale * _shape_error(model.decode(z_mean.expand_as(z)), x),
        }
    return out


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__)
        return 2
    cols = ("unexplained", "lin. unexpl.", "D(E(X))", "D(π(λ))", "D(ridge(λ))", "D(z̄)")
    print("| run | " + " | ".join(f"{s} {c}" for s in ("train", "test") for c in cols) + " |")
    print("|---|" + "---:|" * (2 * len(cols)))
    for run in map(Path, argv):
        rec = latent_fit(run)
        cells = [f"{rec[s][c]:.3g}" for s in ("train", "test") for c in cols]
        name = f"{run.parents[1].name}/{run.stem}" if run.suffix == ".ckpt" else run.name
        print(f"| {name} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
