"""Per-seed numbers behind docs/results/ict_coma/README.md, from the run directories.

    python docs/results/ict_coma/seed_table.py <times.tsv> <run dir> [<run dir> ...]

Run directories are named ``<configuration>_s<seed>``. For each run: wall time (from
``times.tsv``, tab-separated ``name rc start end seconds ...`` as written by
``outputs/i20/run_one.sh``), the full-resolution test errors of ours D(π(λ)) and of the
baselines (``evaluation/shape_from_spectrum.csv``), the autoencoder's own error D(E(X))
(``evaluation/distribution_shift.csv``, test column), the chosen ridge weight, and the
median encoder gradient ratios. Then, per configuration, mean ± sample std over seeds and
the per-seed sign of ours − ridge. Errors ×1e-5 m² (the files are in cm²: ×1e-4 m²/cm²).
"""

from __future__ import annotations

import csv
import json
import re
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "ict"))
from run_table import scalars  # noqa: E402

from spec2shape.evaluation.tables import read_results_csv  # noqa: E402

CM2_TO_E5M2 = 1e-4 / 1e-5  # cm² → ×1e-5 m²


def _shift(run: Path) -> dict[str, float]:
    path = run / "evaluation" / "distribution_shift.csv"
    if not path.is_file():
        return {}
    with open(path, newline="") as fh:
        return {rec["method"]: float(rec["test"]) for rec in csv.DictReader(fh)}


def _record(run: Path) -> dict[str, float]:
    _, rows = read_results_csv(run / "evaluation" / "shape_from_spectrum.csv")
    meta = json.loads((run / "evaluation" / "shape_from_spectrum.json").read_text())
    rec = {row: rows[row]["full"] * CM2_TO_E5M2 for row in rows}
    rec.update({f"{row}@200": rows[row].get("res200", np.nan) * CM2_TO_E5M2 for row in rows})
    shift = _shift(run)
    if "autoencoder" in shift:
        rec["D(E(X))"] = shift["autoencoder"] * CM2_TO_E5M2
    rec["ridge_weight"] = (meta.get("ridge") or {}).get("weight", np.nan)
    s = scalars(run)
    for name in ("rho", "pi"):
        values = s.get(f"train/grad_encoder/{name}_over_recon")
        rec[f"{name}/recon"] = float(np.median(values)) if values else np.nan
    return rec


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__)
        return 2
    times = {f[0]: f for f in (ln.split("\t") for ln in Path(argv[0]).read_text().splitlines())}
    groups: dict[str, list[tuple[int, dict]]] = defaultdict(list)
    cols = ["model", "ridge", "nn_spectrum", "mean_shape", "D(E(X))", "model@200", "ridge@200"]
    print("| run | wall | " + " | ".join(cols) + " | ridge w | ρ/recon | π/recon |")
    print("|---|---:|" + "---:|" * (len(cols) + 3))
    for run in sorted(Path(p) for p in argv[1:]):
        if not (run / "evaluation" / "shape_from_spectrum.csv").is_file():
            continue
        m = re.fullmatch(r"(.+)_s(\d+)", run.name)
        rec = _record(run)
        groups[m.group(1) if m else run.name].append((int(m.group(2)) if m else 0, rec))
        wall = int(times[run.name][4]) if run.name in times else 0
        print(
            f"| {run.name} | {wall // 60} min {wall % 60:02d} s | "
            + " | ".join(f"{rec.get(c, np.nan):.3f}" for c in cols)
            + f" | {rec['ridge_weight']:.3g} | {rec['rho/recon']:.3g} | {rec['pi/recon']:.3g} |"
        )
    print()
    print("| configuration | n | " + " | ".join(cols) + " | ours − ridge per seed |")
    print("|---|---:|" + "---:|" * (len(cols) + 1))
    for name, items in sorted(groups.items()):
        items.sort()
        cells = []
        for c in cols:
            v = np.array([r.get(c, np.nan) for _, r in items])
            std = f" ± {np.std(v, ddof=1):.2f}" if len(v) > 1 else ""
            cells.append(f"{np.mean(v):.2f}{std}")
        signs = ", ".join(f"s{s}: {r['model'] - r['ridge']:+.2f}" for s, r in items if "ridge" in r)
        print(f"| {name} | {len(items)} | " + " | ".join(cells) + f" | {signs} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
