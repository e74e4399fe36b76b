"""Append a run's distribution-shift table to a committed record CSV.

    python docs/results/recommended/collect_shift.py RUN_DIR OUT.csv

RUN_DIR holds the ``record.csv`` of the run (``callbacks=record``) and
``evaluation/distribution_shift.csv`` (``DistributionShiftTable``). One line per method ×
evaluation set (test, ood_identity, ood_expression), in the record format
(``spec2shape.evaluation.callbacks.record``): the run's provenance from its first record line,
``metric`` = the method, ``resolution`` = the set, ``value`` = the mean per-shape squared
vertex error in ``unit`` (the data's length unit squared, from distribution_shift.json).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "src"))

from spec2shape.evaluation.callbacks.record import append_records, read_records  # noqa: E402
from spec2shape.evaluation.tables import read_results_csv  # noqa: E402


def main(argv: list[str]) -> int:
    run, out = Path(argv[0]), Path(argv[1])
    first = read_records(run / "record.csv")[0]
    sets, table = read_results_csv(run / "evaluation" / "distribution_shift.csv")
    unit = json.loads((run / "evaluation" / "distribution_shift.json").read_text())["length_unit"]
    rows = [
        {**first, "metric": method, "resolution": s, "value": repr(float(v[s])), "unit": f"{unit}2"}
        for method, v in table.items()
        for s in sets
        if s in v
    ]
    append_records(out, rows)
    print(f"{len(rows)} lines appended to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
