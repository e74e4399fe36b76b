"""Table 1's isospectralization row, the hybrid and latent refinement, with wall times.

    OMP_NUM_THREADS=1 python benchmarks/bench_isospectralization.py \
        --ckpt <run>/checkpoints/last.ckpt [--data <file>.h5] [--n-shapes 6] \
        [--steps 2000] [--evals 10 20 30] [--hybrid-lr 2.5e-5] [--latent-steps 50] \
        [--log outputs/isospectralization/records.jsonl] [--seed-logs <other seeds' logs>] \
        [--report-dir docs/results/ict]

For a fixed subset of the test shapes (``--n-shapes`` rows evenly spaced over the test
split, always the same ones) and every input resolution (full and the dataset's variants),
runs the methods of :mod:`spec2shape.evaluation.spectral_refinement` and records error and
wall time per shape in a JSON-lines log. Killing and rerunning with the same arguments
continues where it stopped (records already in the log are skipped; a different setting
needs a different ``--log``). Then writes ``<report-dir>/<name>.md`` and ``.csv``, and
every record behind them to ``<name>_records.csv``.

    python benchmarks/bench_isospectralization.py --layer-timing --data <file>.h5

instead times one optimisation step's eigenvalue layer (forward + backward, k = 30) on the
dataset's template (its first shape) for P1 lumped / P1 consistent / P3, against the dense
generalised eigensolver the authors' code uses (``scipy.linalg.eigh`` on the dense pencil),
median of ``--repeats``.
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import pickle
import platform
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch

from spec2shape.baselines import IsospectralizationConfig
from spec2shape.evaluation.spectral_refinement import (
    METHODS,
    ResultLog,
    pick_shapes,
    recomputed_inputs,
    refinement_inputs,
    run_refinement,
    write_refinement_report,
)
from spec2shape.evaluation.tables import resolution_columns
from spec2shape.runs import RunOverrides, open_run


def layer_timing(path: str, repeats: int) -> str:
    """Markdown table of the eigenvalue layer's step time on the template of ``path``."""
    import scipy.linalg

    from spec2shape.data import open_dataset
    from spec2shape.spectral.autograd import fem_eigenvalues, fem_pencil

    with open_dataset(path) as ds:
        v, f = np.asarray(ds.vertices(0), dtype=np.float64), ds.load_faces().astype(np.int64)
    rows = ["| layer | DOFs | forward [s] | backward [s] |", "|---|---:|---:|---:|"]
    for order, mass in ((1, "lumped"), (1, "consistent"), (3, "consistent")):
        fw, bw = [], []
        for _ in range(repeats):
            x = torch.tensor(v, requires_grad=True)
            t0 = time.perf_counter()
            # tol 1e-6 as in the optimisers (P1, ARPACK); P3 uses the block method at tol 0.
            tol = 1e-6 if order == 1 else 0.0
            lam = fem_eigenvalues(x, f, 30, order=order, mass=mass, tol=tol)
            t1 = time.perf_counter()
            lam.sum().backward()
            fw.append(t1 - t0)
            bw.append(time.perf_counter() - t1)
        n = fem_pencil(v, f, order=order, mass=mass)[0].shape[0]
        rows.append(
            f"| P{order} {mass} (sparse) | {n} | {np.median(fw):.3f} | {np.median(bw):.3f} |"
        )
    K, M = fem_pencil(v, f, order=1, mass="lumped")
    dense = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        scipy.linalg.eigh(K.toarray(), M.toarray(), subset_by_index=(0, 30))
        dense.append(time.perf_counter() - t0)
    rows.append(
        f"| P1 lumped, dense `eigh` (forward only) | {K.shape[0]} | {np.median(dense):.3f} | – |"
    )
    return "\n".join(rows)


def log_paths(args) -> list[str]:
    return [args.log, *args.extra_logs, *args.seed_logs]


def logged_runs(records: list[dict], args) -> list[list[dict]]:
    """One record list per trained model: this log (+ ``--extra-logs``), then each
    ``--seed-logs`` item (a model's logs joined by commas). A log that does not exist is an
    error (a mistyped path would otherwise count as a model without records)."""
    extra = [*args.extra_logs, *(path for item in args.seed_logs for path in item.split(","))]
    missing = [path for path in extra if not Path(path).is_file()]
    if missing:
        raise SystemExit(
            f"no such result log: {', '.join(missing)}; check --extra-logs/--seed-logs."
        )
    runs = [records + [r for extra in args.extra_logs for r in ResultLog(extra).records]]
    runs += [
        [r for path in item.split(",") for r in ResultLog(path).records] for item in args.seed_logs
    ]
    return runs


def write_records(path: Path, runs: list[list[dict]]) -> None:
    """Every record behind the tables, one row each; ``model`` numbers the runs (0 = --log)."""
    fields = ["model", "shape", "column", "method", "error", "seconds", "spectrum_error"]
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fields, extrasaction="ignore")
        writer.writeheader()
        for i, run_records in enumerate(runs):
            for r in sorted(run_records, key=ResultLog.key):
                writer.writerow({"model": i, **r})


def write_reports(args, runs: list[list[dict]], columns, header: str) -> None:
    """``<report-dir>/<name>.md`` / ``.csv`` and ``<name>_records.csv``; prints the Markdown."""
    path = write_refinement_report(
        runs,
        args.report_dir,
        columns,
        length_unit_m=args.length_unit_m,
        name=args.name,
        header=header,
    )
    write_records(path.with_name(f"{args.name}_records.csv"), runs)
    print(path.read_text())


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--ckpt", default=None)
    p.add_argument("--layer-timing", action="store_true")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--data", default=None, help="dataset path (default: the run's)")
    p.add_argument("--n-shapes", type=int, default=6)
    p.add_argument(
        "--only-rows", type=int, nargs="*", default=None, help="run only these rows of the subset"
    )
    p.add_argument("--columns", nargs="*", default=None, help="default: full + all variants")
    p.add_argument("--methods", nargs="*", default=list(METHODS), choices=METHODS)
    p.add_argument("--steps", type=int, default=2000, help="isospectralization steps per stage")
    p.add_argument("--evals", type=int, nargs="*", default=[10, 20, 30])
    p.add_argument("--lr", type=float, default=2.5e-4)
    p.add_argument("--hybrid-lr", type=float, default=None, help="lr of iso_hybrid (default: --lr)")
    p.add_argument("--length-unit-m", type=float, default=0.01, help="ICT-FaceKit: cm")
    p.add_argument("--latent-steps", type=int, default=50)
    p.add_argument("--latent-lr", type=float, default=1e-2)
    p.add_argument("--spectrum-order", type=int, default=3)
    p.add_argument(
        "--targets",
        choices=["file", "recompute"],
        default="file",
        help="file: the dataset's spectra; recompute: cubic FEM of the subset's meshes",
    )
    p.add_argument("--k", type=int, default=30, help="eigenvalues (recompute)")
    p.add_argument("--log", default="outputs/isospectralization/records.jsonl")
    p.add_argument("--report-dir", default="docs/results/ict")
    p.add_argument(
        "--extra-logs",
        nargs="*",
        default=[],
        help="more logs of the same model (e.g. other methods run in another process), "
        "merged into this log's run for the report",
    )
    p.add_argument(
        "--seed-logs",
        nargs="*",
        default=[],
        help="logs of the same subset from other trained models (seeds), one item per model "
        "(a model's logs joined by commas): the report gives mean ± std over the models",
    )
    p.add_argument("--name", default="isospectralization")
    p.add_argument(
        "--report-only",
        action="store_true",
        help="compute nothing: re-make the tables from --log, --extra-logs and --seed-logs "
        "(--columns default: every column in the logs)",
    )
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    torch.set_num_threads(1)
    if args.layer_timing:
        if not args.data:
            p.error("--layer-timing needs --data")
        print(layer_timing(args.data, args.repeats))
        return

    if args.report_only:
        if not Path(args.log).is_file():
            raise SystemExit(
                f"--report-only: no such result log {args.log}; pass an existing --log."
            )
        runs = logged_runs(ResultLog(args.log).records, args)
        variants = {r["column"] for run_ in runs for r in run_} - {"full"}
        columns = args.columns or resolution_columns(sorted(variants))
        header = (
            f"# Isospectralization, hybrid and latent refinement on ICT-FaceKit "
            f"(`benchmarks/bench_isospectralization.py --report-only`)\n\n"
            f"Tables re-made from the logs {', '.join(log_paths(args))} "
            f"({len(runs)} model(s)); the settings of each are in its `.settings.json`."
        )
        write_reports(args, runs, columns, header)
        return

    moved = RunOverrides(data={"path": args.data}) if args.data else None
    run = open_run(args.ckpt, overrides=moved) if args.ckpt else None
    if args.targets == "file":
        if run is None:
            p.error("--targets file reads the run's datamodule: pass --ckpt")
        dm = run.datamodule("test")
        data_path = str(dm.path)
        shapes = pick_shapes(dm.split_indices("test"), args.n_shapes)
        inputs = refinement_inputs(dm, shapes)
        variants = list(dm.variants)
    else:
        data_path = args.data or (str(run.data_config().path) if run else None)
        if data_path is None:
            p.error("--targets recompute needs --data or --ckpt")
        # The recomputed cubic targets are cached next to the log (minutes under load).
        cache = Path(args.log).with_suffix(f".inputs-{args.n_shapes}-k{args.k}.pkl")
        if cache.exists():
            inputs = pickle.loads(cache.read_bytes())
        else:
            inputs = recomputed_inputs(data_path, args.n_shapes, args.k)
            cache.parent.mkdir(parents=True, exist_ok=True)
            cache.write_bytes(pickle.dumps(inputs))
        shapes = inputs["shapes"]
        variants = sorted({c for (_, c) in inputs["targets"] if c != "full"})
    if args.only_rows is not None:
        inputs["truth"] = {r: x for r, x in inputs["truth"].items() if r in args.only_rows}
    if run is None and set(args.methods) != {"iso_mean"}:
        p.error("methods other than iso_mean need --ckpt")
    columns = args.columns or resolution_columns(variants)
    cfg = IsospectralizationConfig(
        evals=tuple(args.evals), steps=args.steps, lr=args.lr, length_unit_m=args.length_unit_m
    )
    hybrid_cfg = replace(cfg, lr=args.hybrid_lr) if args.hybrid_lr is not None else cfg
    settings = {
        "data": data_path,
        "targets": args.targets,
        "shapes": shapes,
        "columns": columns,
        "isospectralization": asdict(cfg),
        "hybrid": asdict(hybrid_cfg),
        "latent_steps": args.latent_steps,
        "latent_lr": args.latent_lr,
        "spectrum_order": args.spectrum_order,
    }
    log_path = Path(args.log)
    meta = log_path.with_suffix(".settings.json")
    # Records are keyed by (shape, column, method): shapes, methods and the checkpoint may
    # change between invocations, every other setting must not.
    settings = json.loads(json.dumps(settings))  # tuples → lists, as read back
    same = {k: v for k, v in settings.items() if k != "shapes"}
    if (
        meta.exists()
        and {k: v for k, v in json.loads(meta.read_text()).items() if k != "shapes"} != same
    ):
        raise SystemExit(
            f"{log_path} was written with other settings ({meta}); pass another --log to "
            "start a new run, or the same arguments to resume it."
        )
    log_path.parent.mkdir(parents=True, exist_ok=True)
    meta.write_text(json.dumps(settings, indent=2))

    start = time.perf_counter()
    records = run_refinement(
        run.model if run else None,
        inputs,
        log_path,
        columns=columns,
        methods=args.methods,
        iso_config=cfg,
        hybrid_config=hybrid_cfg,
        latent_steps=args.latent_steps,
        latent_lr=args.latent_lr,
        spectrum_order=args.spectrum_order,
    )
    elapsed = time.perf_counter() - start
    logs = ", ".join(log_paths(args))
    runs = logged_runs(records, args)
    header = (
        f"# Isospectralization, hybrid and latent refinement on ICT-FaceKit "
        f"(`benchmarks/bench_isospectralization.py`)\n\n"
        f"Checkpoint `{args.ckpt}`, data `{data_path}` (targets: {args.targets}); "
        f"test rows {shapes}; isospectralization "
        f"stages {list(cfg.evals)} × {cfg.steps} steps (lr {cfg.lr}, hybrid lr "
        f"{hybrid_cfg.lr}, clip {cfg.clip}, P{cfg.order} {cfg.mass} mass), "
        f"{len(runs)} model(s) (logs: {logs}), latent "
        f"refinement {args.latent_steps} steps (lr "
        f"{args.latent_lr}). Machine: {platform.processor() or platform.machine()}, torch "
        f"{torch.__version__}, one thread; this invocation {elapsed:.0f} s."
    )
    write_reports(args, runs, columns, header)


if __name__ == "__main__":
    from spec2shape.cli import user_errors

    with user_errors("bench_isospectralization"):  # bad input: one message, exit status 2
        main()
