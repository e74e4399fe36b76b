"""Table 1's isospectralization row, the hybrid and latent refinement, with wall times.

    OMP_NUM_THREADS=1 python benchmarks/bench_isospectralization.py \
        --ckpt <run>/checkpoints/last.ckpt [--data <file>.h5] [--n-shapes 6] \
        [--steps 2000] [--evals 10 20 30] [--latent-steps 50] \
        [--log outputs/isospectralization/records.jsonl] [--report-dir docs/results/ict]

For a fixed subset of the test shapes (``--n-shapes`` rows evenly spaced over the test
split, always the same ones) and every input resolution (full and the dataset's variants),
runs the methods of :mod:`spec2shape.evaluation.spectral_refinement` and records error and
wall time per shape in a JSON-lines log. Killing and rerunning with the same arguments
continues where it stopped (records already in the log are skipped; a different setting
needs a different ``--log``). Then writes ``<report-dir>/<name>.md`` and ``.csv``.
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from spec2shape.baselines import IsospectralizationConfig
from spec2shape.checkpoints import load_trained
from spec2shape.evaluation.report import resolution_columns
from spec2shape.evaluation.spectral_refinement import (
    METHODS,
    refinement_inputs,
    run_refinement,
    write_refinement_report,
)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--ckpt", required=True)
    p.add_argument("--data", default=None, help="dataset path (default: the run's)")
    p.add_argument("--n-shapes", type=int, default=6)
    p.add_argument("--columns", nargs="*", default=None, help="default: full + all variants")
    p.add_argument("--methods", nargs="*", default=list(METHODS), choices=METHODS)
    p.add_argument("--steps", type=int, default=2000, help="isospectralization steps per stage")
    p.add_argument("--evals", type=int, nargs="*", default=[10, 20, 30])
    p.add_argument("--lr", type=float, default=2.5e-4)
    p.add_argument("--length-unit-m", type=float, default=0.01, help="ICT-FaceKit: cm")
    p.add_argument("--latent-steps", type=int, default=50)
    p.add_argument("--latent-lr", type=float, default=1e-2)
    p.add_argument("--spectrum-order", type=int, default=3)
    p.add_argument("--log", default="outputs/isospectralization/records.jsonl")
    p.add_argument("--report-dir", default="docs/results/ict")
    p.add_argument("--name", default="isospectralization")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    torch.set_num_threads(1)

    run = load_trained(args.ckpt)
    overrides = {"path": args.data} if args.data else {}
    dm = run.datamodule("test", **overrides)
    test = np.sort(dm.split_indices("test"))
    pick = np.unique(np.linspace(0, test.size - 1, min(args.n_shapes, test.size)).round())
    shapes = [int(test[int(i)]) for i in pick]
    inputs = refinement_inputs(dm, shapes)
    columns = args.columns or resolution_columns(dm.variants)
    cfg = IsospectralizationConfig(
        evals=tuple(args.evals), steps=args.steps, lr=args.lr, length_unit_m=args.length_unit_m
    )
    settings = {
        "ckpt": str(args.ckpt),
        "data": str(dm.path),
        "shapes": shapes,
        "columns": columns,
        "methods": args.methods,
        "isospectralization": asdict(cfg),
        "latent_steps": args.latent_steps,
        "latent_lr": args.latent_lr,
        "spectrum_order": args.spectrum_order,
    }
    log_path = Path(args.log)
    meta = log_path.with_suffix(".settings.json")
    if meta.exists() and json.loads(meta.read_text()) != settings:
        raise SystemExit(
            f"{log_path} was written with other settings ({meta}); pass another --log to "
            "start a new run, or the same arguments to resume it."
        )
    log_path.parent.mkdir(parents=True, exist_ok=True)
    meta.write_text(json.dumps(settings, indent=2))

    start = time.perf_counter()
    records = run_refinement(
        run.model,
        inputs,
        log_path,
        columns=columns,
        methods=args.methods,
        iso_config=cfg,
        latent_steps=args.latent_steps,
        latent_lr=args.latent_lr,
        spectrum_order=args.spectrum_order,
    )
    elapsed = time.perf_counter() - start
    header = (
        f"# Isospectralization, hybrid and latent refinement on ICT-FaceKit "
        f"(`benchmarks/bench_isospectralization.py`)\n\n"
        f"Checkpoint `{args.ckpt}`, data `{dm.path}`; test rows {shapes}; isospectralization "
        f"stages {list(cfg.evals)} × {cfg.steps} steps (lr {cfg.lr}, clip {cfg.clip}, P"
        f"{cfg.order} {cfg.mass} mass), latent refinement {args.latent_steps} steps (lr "
        f"{args.latent_lr}). Machine: {platform.processor() or platform.machine()}, torch "
        f"{torch.__version__}, one thread; this invocation {elapsed:.0f} s."
    )
    path = write_refinement_report(
        records,
        args.report_dir,
        columns,
        length_unit_m=args.length_unit_m,
        name=args.name,
        header=header,
    )
    print(path.read_text())


if __name__ == "__main__":
    main()
