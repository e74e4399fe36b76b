"""An ensemble over seeds: the mean of several trained runs' D(π(λ)), as a record.

    python docs/results/recommended/ensemble.py OUT.csv RUN_DIR RUN_DIR ... [--shift]

The runs (same configuration and data, different seeds; each directory as ``src/train.py``
leaves it, with ``checkpoints/last.ckpt`` — the weights the run's own record tested — and
``record.csv``) are opened with ``spec2shape.runs.open_run``. Each member predicts
D(π(λ)) on the test split (``full``) and on every re-meshed test variant (``res*``); the
ensemble's prediction is the members' mean and its error the first model's
``reconstruction_error`` against the full-resolution shape (the records' metric).

Without ``--shift`` the lines go to a run-record CSV (``metric`` = ``model`` at ``full`` /
``res*``, ×1e-5 m², and the training-free baselines copied from the first member's
``record.csv``, which are the same for every member). With ``--shift`` they go to a
distribution-shift CSV (``collect_shift.py``'s format: ``resolution`` = the evaluation set,
test and every ``ood_*`` split, ``value`` in the data's unit², the baselines copied from the
first member's ``evaluation/distribution_shift.csv``). Provenance: the first member's record
line, with ``overrides`` = the members' own plus ``ensemble=N``, ``seed`` = the members'
seeds joined by ``+``, and ``run_dir`` = the member directories joined by ``+``.
"""

from __future__ import annotations

import argparse
import sys
import uuid
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "docs" / "results" / "ict_coma"))

from tables import configuration  # noqa: E402  (docs/results/ict_coma/tables.py)

from spec2shape.data.schema import length_unit_metres  # noqa: E402
from spec2shape.data.store import open_dataset  # noqa: E402
from spec2shape.errors import InputError  # noqa: E402
from spec2shape.evaluation.callbacks.record import append_records, read_records  # noqa: E402
from spec2shape.evaluation.tables import read_results_csv  # noqa: E402
from spec2shape.runs.run import open_run  # noqa: E402

MODEL_METRICS = ("model",)


def _sets(dm, shift: bool) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """evaluation column -> (eigenvalues (Q, k), full-resolution targets (Q, n, d))."""
    test_x = dm.split_shapes("test")
    sets = {"test" if shift else "full": (dm.split_evals("test"), test_x)}
    if shift:
        with open_dataset(dm.path) as ds:
            vertices, evals = ds.load_vertices(), ds.evals_for(dm.k)
            for name in ds.split_names:
                if name.startswith("ood_"):
                    rows = ds.split_indices(name)
                    sets[name] = (evals[rows], vertices[rows])
        return sets
    for name, (lam, where) in dm.split_variant_evals("test").items():
        sets[name] = (lam, test_x[where])
    return sets


def ensemble_rows(out: Path, run_dirs: list[Path], shift: bool) -> list[dict]:
    if len(run_dirs) < 2:
        raise InputError("ensemble.py: an ensemble needs at least 2 run directories.")
    members = [read_records(d / "record.csv") for d in run_dirs]
    configs = {configuration(m[0]["overrides"]) for m in members}
    if len(configs) != 1:
        raise InputError(f"ensemble.py: the runs differ beyond their seeds: {sorted(configs)}")
    runs = [open_run(ckpt_path=d / "checkpoints" / "last.ckpt") for d in run_dirs]
    dm = runs[0].datamodule("test")
    models = [r.model for r in runs]
    with torch.no_grad():
        errors = {}
        for column, (evals, x) in _sets(dm, shift).items():
            lam = torch.as_tensor(evals, dtype=torch.float32)
            mean = torch.stack([m.shape_from_spectrum(lam) for m in models]).mean(0)
            target = torch.as_tensor(np.asarray(x), dtype=torch.float32)
            errors[column] = float(models[0].reconstruction_error(mean, target).mean())
    first = members[0][0]
    seeds = "+".join(m[0]["seed"] for m in members)
    common = {
        **first,
        "run_id": uuid.uuid4().hex[:12],
        "finished_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "overrides": f"{configs.pop()} ensemble={len(run_dirs)}",
        "seed": seeds,
        "data_seed": seeds,
        "run_dir": "+".join(str(d) for d in run_dirs),
    }
    rows = []
    if shift:
        unit = f"{dm.length_unit}2"
        sets, table = read_results_csv(run_dirs[0] / "evaluation" / "distribution_shift.csv")
        baselines = [(method, s, float(v[s])) for method, v in table.items() for s in sets
                     if s in v and method not in (*MODEL_METRICS, "autoencoder")]  # fmt: skip
        scale = 1.0
    else:
        unit = first["unit"]
        kept = ("ridge", "nn_spectrum", "mean_shape", "pca_floor")
        baselines = [(r["metric"], r["resolution"], float(r["value"])) for r in members[0]
                     if r["metric"] in kept]  # fmt: skip
        scale = length_unit_metres(dm.length_unit) ** 2 / 1e-5
    for column, value in errors.items():
        rows.append({**common, "metric": "model", "resolution": column,
                     "value": repr(value * scale), "unit": unit})  # fmt: skip
    for metric, column, value in baselines:
        rows.append({**common, "metric": metric, "resolution": column, "value": repr(value),
                     "unit": unit})  # fmt: skip
    append_records(out, rows)
    return rows


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--shift", action="store_true")
    args = parser.parse_args(argv)
    for r in ensemble_rows(args.out, args.runs, args.shift):
        if r["metric"] in ("model", "ridge"):
            print(r["metric"], r["resolution"], f"{float(r['value']):.5g}", r["unit"])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
