"""Validation curve of running (or finished) runs, from their CSV logs.

    python docs/results/ict_coma/val_curve.py <run dir> [<run dir> ...]

Prints, per run, the epochs finished, the last.ckpt epoch (what a resume continues from) and
``val/sfs_error`` (×1e-5 m²; the file's cm² × 10) at epochs 0, 1, 2, 5, 10, 20, 50, 100,
200, 500, 1000, 1999 and the last one; runs resumed into ``<name>_r<k>`` continue the
curve of ``<name>``.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import torch

MARKS = (0, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 1999)


def curve(run: Path) -> dict[int, float]:
    out = {}
    for path in sorted(run.glob("csv/**/metrics.csv")):
        with open(path, newline="") as fh:
            for rec in csv.DictReader(fh):
                if rec.get("val/sfs_error"):
                    out[int(rec["epoch"])] = float(rec["val/sfs_error"]) * 10.0
    return out


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__)
        return 2
    for run in map(Path, argv):
        values = curve(run)
        last = run / "checkpoints" / "last.ckpt"
        ckpt_epoch = (
            torch.load(last, map_location="cpu", weights_only=False)["epoch"]
            if last.is_file()
            else None
        )
        marks = [e for e in MARKS if e in values] + ([max(values)] if values else [])
        cells = ", ".join(f"{e}: {values[e]:.2f}" for e in dict.fromkeys(marks))
        print(f"{run.name}: {len(values)} epochs validated, last.ckpt epoch {ckpt_epoch}; {cells}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
