"""Training throughput (Lightning vs. plain PyTorch) and shape-from-spectrum latency.

    python benchmarks/bench_train.py [--vertices 6700] [--steps 60] [--repeats 3]

* Training: the mesh MLP model of ``conf/model/mesh_mlp.yaml`` on an ICT-sized mesh
  (default 6,700 vertices, batch 16, k = latent = 30) over in-memory random shapes; the
  same number of optimiser steps through ``pl.Trainer.fit`` and through a hand-written loop
  (same DataLoader, loss and optimizer), alternated, median samples/s of ``--repeats`` runs.
* Inference: median latency of ``shape_from_spectrum`` (eval mode, ``torch.inference_mode``)
  for batch 1 and batch 1024.

Prints a Markdown table. Data are random: only timings are measured.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from pathlib import Path

import pytorch_lightning as pl
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from torch.utils.data import DataLoader, Dataset

from spec2shape.models import SpectralAutoencoder

CONF = Path(__file__).resolve().parents[1] / "conf"


def build_model(n_vertices: int) -> SpectralAutoencoder:
    """The model of ``conf/model/mesh_mlp.yaml`` (optimizer included) for a 3D mesh."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=["model=mesh_mlp", "paths.output_dir=."])
    cfg.model.n_vertices, cfg.model.dim = n_vertices, 3
    return instantiate(cfg.model)


class RandomShapes(Dataset):
    def __init__(self, n_shapes: int, n_vertices: int, k: int, seed: int = 0):
        g = torch.Generator().manual_seed(seed)
        self.vertices = 0.1 * torch.randn(n_shapes, n_vertices, 3, generator=g)
        self.evals = torch.sort(100 * torch.rand(n_shapes, k, generator=g) + 1, dim=1).values

    def __len__(self) -> int:
        return len(self.evals)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return {"vertices": self.vertices[i], "evals": self.evals[i], "index": torch.tensor(i)}


class _FitTimer(pl.Callback):
    """Wall time from the first to the end of the last training batch (excludes the
    trainer's one-time setup, as the plain loop has none)."""

    def on_train_start(self, trainer, pl_module):
        self.t0 = time.perf_counter()

    def on_train_end(self, trainer, pl_module):
        self.elapsed = time.perf_counter() - self.t0


def lightning_run(model, loader, steps: int) -> float:
    model.set_spectrum_stats(loader.dataset.evals)
    timer = _FitTimer()
    trainer = pl.Trainer(
        max_steps=steps, accelerator="cpu", devices=1, logger=False, callbacks=[timer],
        enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
        limit_val_batches=0, num_sanity_val_steps=0,
    )  # fmt: skip
    trainer.fit(model, loader)
    return timer.elapsed


def plain_run(model, loader, steps: int) -> float:
    model.set_spectrum_stats(loader.dataset.evals)
    opt = model.configure_optimizers()  # the same optimizer as the Lightning run
    model.train()
    t0 = time.perf_counter()
    done = 0
    while done < steps:
        for batch_idx, batch in enumerate(loader):
            terms = model._losses(batch)
            model._check_finite(terms, batch, batch_idx, "train")
            opt.zero_grad(set_to_none=True)
            terms["loss"].backward()
            opt.step()
            done += 1
            if done == steps:
                break
    return time.perf_counter() - t0


def latency(model, batch: int, k: int, repeats: int) -> float:
    evals = torch.sort(100 * torch.rand(batch, k) + 1, dim=1).values
    times = []
    with torch.inference_mode():
        for _ in range(5):
            model.shape_from_spectrum(evals)
        for _ in range(repeats):
            t0 = time.perf_counter()
            model.shape_from_spectrum(evals)
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, default=6700)
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--steps", type=int, default=60, help="optimiser steps per run")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    warnings.filterwarnings("ignore", ".*does not have many workers.*")
    torch.manual_seed(0)

    data = RandomShapes(args.batch_size * args.steps, args.vertices, 30)
    loader = DataLoader(data, batch_size=args.batch_size, shuffle=True, drop_last=True)
    plain_run(build_model(args.vertices), loader, 5)  # warm-up (allocator, kernels)
    lit, plain = [], []
    for _ in range(args.repeats):
        samples = args.steps * args.batch_size
        lit.append(samples / lightning_run(build_model(args.vertices), loader, args.steps))
        plain.append(samples / plain_run(build_model(args.vertices), loader, args.steps))
    lit_med, plain_med = statistics.median(lit), statistics.median(plain)

    model = build_model(args.vertices).eval()
    lat1 = latency(model, 1, 30, 300)
    lat1024 = latency(model, 1024, 30, 10)

    print(f"\nCPU threads: {torch.get_num_threads()}, torch {torch.__version__}, "
          f"pytorch-lightning {pl.__version__}, mesh {args.vertices} vertices, "
          f"batch {args.batch_size}, {args.steps} steps x {args.repeats} repeats\n")  # fmt: skip
    print("| measurement | value |")
    print("|---|---|")
    print(f"| training, Lightning loop (samples/s, median) | {lit_med:.0f} |")
    print(f"| training, plain PyTorch loop (samples/s, median) | {plain_med:.0f} |")
    # Runs alternate, so the ratio within each pair cancels slow drifts of machine load.
    pair_ratio = statistics.median(a / b for a, b in zip(lit, plain, strict=True))
    print(f"| Lightning / plain (median of paired ratios) | {pair_ratio:.2f} |")
    print(f"| shape_from_spectrum latency, batch 1 (ms, median) | {1e3 * lat1:.3f} |")
    print(f"| shape_from_spectrum latency, batch 1024 (ms, median) | {1e3 * lat1024:.1f} |")
    print(f"| shape_from_spectrum throughput, batch 1024 (shapes/s) | {1024 / lat1024:.0f} |")
    print(
        f"\nraw samples/s: Lightning {[round(x) for x in lit]}, plain {[round(x) for x in plain]}"
    )


if __name__ == "__main__":
    from spec2shape.cli import user_errors

    with user_errors("bench_train"):  # bad input: one message, exit status 2
        main()
