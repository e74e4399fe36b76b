"""The shipped `synthetic` model of commit cf1b31b (trained on the articulated tubes, the old
default) on the articulated file's test split: D(π(λ)) and D(E(X)), m², one CSV row.

    git checkout cf1b31b -- src/spec2shape/runs/pretrained/synthetic   # the old model files
    python docs/results/synthetic/old_model_eval.py --data FILE --out CSV

FILE: `python data_prep/synthetic.py --articulated --K 30 --out FILE` (the same shapes and
split as the old default, λ1..30 the same to the solver's tolerance).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
import torch

from spec2shape.data.store import open_dataset
from spec2shape.runs import open_run


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--data", required=True)
    p.add_argument("--out", required=True)
    args = p.parse_args()
    model = open_run(pretrained="synthetic").model
    with open_dataset(args.data) as ds:
        te = np.asarray(ds.split_indices("test"))
        x = torch.as_tensor(ds.load_vertices()[te]).float()
        lam = torch.as_tensor(np.asarray(ds.evals)[te, :30]).float()
    with torch.no_grad():
        dpi = float(((model.shape_from_spectrum(lam) - x) ** 2).sum(-1).mean(-1).mean())
        dex = float(((model(x) - x) ** 2).sum(-1).mean(-1).mean())
    row = {
        "candidate": "articulated",
        "data": Path(args.data).name,
        "seed": 42,
        "epochs": 100,
        "train_args": "shipped model of cf1b31b",
        "load_before": "",
        "train_wall_s": 604.0,
        "load_after": "",
        "dpi": dpi,
        "dex": dex,
        "run": "spec2shape.runs.pretrained synthetic @ cf1b31b",
    }
    with Path(args.out).open("a", newline="") as fh:
        csv.DictWriter(fh, fieldnames=list(row)).writerow(row)
    print(row)


if __name__ == "__main__":
    main()
