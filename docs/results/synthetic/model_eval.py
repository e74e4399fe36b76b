"""Train (optionally) and score the mesh MLP on a synthetic candidate file; one CSV row per run.

    python docs/results/synthetic/model_eval.py --data FILE --candidate NAME --seed S \
        --out CSV [--epochs E] [--train-args "key=value ..."] [--run-dir DIR]

Trains with ``python src/train.py data.path=FILE seed=S trainer.max_epochs=E ...`` (the
default model, ``conf/model/mesh_mlp.yaml``), timing the command (wall seconds, load average
before and after), then loads ``checkpoints/last.ckpt`` (the weights after the last epoch,
what the Table-1 rows test) and writes, on the test split, in m² (mean over test shapes of
the mean squared vertex distance): ``dpi`` = D(π(λ)), ``dex`` = D(E(X)) (the autoencoder's
floor). The baselines on the same file and split are in baselines.py's CSV.
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

import torch
from baselines import append_row  # this folder's script: run as python docs/results/synthetic/…

from spec2shape.runs import open_run

REPO = Path(__file__).resolve().parents[3]


def _err(pred, target) -> float:
    return float(((pred.double() - target.double()) ** 2).sum(-1).mean(-1).mean())


@torch.no_grad()
def score(ckpt: Path) -> dict:
    trained = open_run(ckpt)
    model = trained.model.eval()
    dm = trained.datamodule("fit")
    x = torch.as_tensor(dm.split_shapes("test")).float()
    lam = torch.as_tensor(dm.split_evals("test")).float()
    return {
        "dpi": _err(model.shape_from_spectrum(lam), x),
        "dex": _err(model(x), x),
    }


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--data", required=True)
    p.add_argument("--candidate", required=True)
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--epochs", type=int, default=100)
    p.add_argument("--train-args", default="")
    p.add_argument("--run-dir", default=None)
    p.add_argument("--out", required=True)
    args = p.parse_args()
    run = Path(args.run_dir or f"/tmp/s2s/runs/{args.candidate}_s{args.seed}")
    row = {
        "candidate": args.candidate,
        "data": Path(args.data).name,
        "seed": args.seed,
        "epochs": args.epochs,
        "train_args": args.train_args,
    }
    if not (run / "checkpoints" / "last.ckpt").exists():
        cmd = [
            sys.executable,
            "src/train.py",
            f"data.path={args.data}",
            f"seed={args.seed}",
            f"trainer.max_epochs={args.epochs}",
            "trainer.enable_progress_bar=false",
            f"hydra.run.dir={run}",
            *shlex.split(args.train_args),
        ]
        row["load_before"] = os.getloadavg()[0]
        t = time.perf_counter()
        with open(str(run) + ".log", "w") as log:
            subprocess.run(cmd, cwd=REPO, check=True, stdout=log, stderr=subprocess.STDOUT)
        row["train_wall_s"] = round(time.perf_counter() - t, 1)
        row["load_after"] = os.getloadavg()[0]
    row.update(score(run / "checkpoints" / "last.ckpt"))
    row["run"] = str(run)
    out = Path(args.out)
    fields = [
        "candidate",
        "data",
        "seed",
        "epochs",
        "train_args",
        "load_before",
        "train_wall_s",
        "load_after",
        "cpu_s",
        "dpi",
        "dex",
        "run",
    ]
    append_row(out, row, fields)


if __name__ == "__main__":
    main()
