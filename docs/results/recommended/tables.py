"""The "which model should I use" tables of docs/recommended.md, from the committed records.

    python docs/results/recommended/tables.py            # print
    python docs/results/recommended/tables.py --update   # rewrite the block in docs/recommended.md

Sources (all in the format of the ``record`` callback, spec2shape.evaluation.callbacks.record):
docs/results/ict_coma/runs.csv (the COMA-like identity folds, ×1e-5 m²),
docs/results/recommended/ict_face_runs.csv (the in-distribution ICT split, ×1e-5 m²),
docs/results/recommended/ict_ood_shift.csv (ICT-FaceKit in and out of distribution, cm²,
written by collect_shift.py) and docs/results/recommended/synthetic_runs.csv (the embedded
default, ×1e-5 m²). Per benchmark, one row per configuration (the paper's model under the
project's and the authors' parametrisation, the recommended model and its ablations; runs at
the experiment's α and 100 epochs only) and column (resolution or evaluation set): the
mean ± std (ddof 1) of D(π(λ))'s error over the runs (folds × seeds), and on how many runs it
is below ridge λ → X of the same fold / data (each run against its own fold's ridge); then the
training-free baselines (mean ± std over the folds). ``tests/test_recommended.py`` fails when
the committed block differs.
"""

from __future__ import annotations

import statistics
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "docs" / "results" / "ict_coma"))

from tables import baseline_per_fold, configuration, index_records  # noqa: E402  (docs/results/ict_coma/tables.py)

from spec2shape.evaluation.callbacks.record import read_records  # noqa: E402

DOC = ROOT / "docs" / "recommended.md"
BEGIN = "<!-- recommended/tables.py: begin (generated from the records; do not edit by hand) -->"
END = "<!-- recommended/tables.py: end -->"
CV_RIDGE = ROOT / "docs" / "results" / "recommended" / "cv_ridge_runs.csv"
CV_RIDGE_LABEL = (
    "ridge λ → X, weight by CV over the training identities (random folds without them; "
    "cv_ridge.py)"
)
RESOLUTIONS = ("full", "res1000", "res500", "res200")
SHIFT_SETS = ("test", "ood_expression", "ood_identity")
BENCHMARKS = (
    ("COMA-like ICT, 6 unseen identities (leave-one-subject-out folds), ×1e-5 m²",
     ROOT / "docs" / "results" / "ict_coma" / "runs.csv", "{:.2f}", RESOLUTIONS,
     "ict_coma_folds.h5"),
    ("ICT-FaceKit in-distribution split of docs/results/ict (360 training identities, 1,800 / "
     "100 / 100 shapes, 2,020 vertices; test identities unseen, same distribution), ×1e-5 m²",
     ROOT / "docs" / "results" / "recommended" / "ict_face_runs.csv", "{:.3f}", RESOLUTIONS,
     "ict_face_coma.h5"),
    ("ICT-FaceKit, 100 identities (240 / 30 / 30 shapes, 1,022 vertices): unseen identities of "
     "the training distribution (test), new expressions (ood_expression), identities at twice "
     "the training spread (ood_identity), cm²",
     ROOT / "docs" / "results" / "recommended" / "ict_ood_shift.csv", "{:.4f}", SHIFT_SETS,
     "ict_ood.h5"),
    ("Embedded default (synthetic tubes, `python src/train.py`), ×1e-5 m²",
     ROOT / "docs" / "results" / "recommended" / "synthetic_runs.csv", "{:.1f}", RESOLUTIONS,
     "synthetic.h5"),
)  # fmt: skip
# The overrides that tell the configurations apart (beyond the benchmark's common ones).
CONFIGS = (
    ("paper's model, project parametrisation, ρ", ("model.use_rho=true",) ),
    ("paper's model, authors' preset, ρ", ("model.use_rho=true", "model=mesh_mlp_authors") ),
    ("**recommended**", ("model=recommended",) ),
    ("recommended, ridge map alone (no residual)",
     ("model=recommended", "model.pi.residual=false") ),
    ("recommended, raw λ (no λ^-1/2)", ("model=recommended", "model.pi.transform=none") ),
    ("recommended, log λ (not λ^-1/2)", ("model=recommended", "model.pi.transform=log") ),
    ("recommended, CV over random folds (not identities)",
     ("model=recommended", "model.pi.group_label=null") ),
    ("recommended, ridge part also fitted on re-meshed training spectra",
     ("model=recommended", "model.pi.remeshed_rows=true") ),
    ("recommended, one ridge weight per latent coordinate",
     ("model=recommended", "model.pi.per_component=true") ),
    ("recommended, early stopping (tested at the best val/sfs_error epoch)",
     ("model=recommended", "test_ckpt=best") ),
    ("recommended, ensemble: mean D(π(λ)) of 3 seeds (ensemble.py)",
     ("model=recommended", "ensemble=3") ),
)  # fmt: skip
_VARIANT_KEYS = ("model=", "model.use_rho=", "model.pi.", "model.alpha=", "ensemble=",
                 "test_ckpt=")  # fmt: skip
BASELINES = (("ridge", "ridge λ → X (weight on the validation split)"),
             ("nn_spectrum", "NN (spectrum)"), ("mean_shape", "training mean shape"),
             ("pca_floor", "PCA-k floor (full only)"))  # fmt: skip


def _label(config: str) -> str | None:
    variant = {o for o in config.split() if o.startswith(_VARIANT_KEYS)}
    if "model.use_rho=false" in variant or any(o.startswith("model.alpha=") for o in variant):
        return None
    variant.discard("model.use_rho=true")
    for label, keys in CONFIGS:
        if variant == set(keys) - {"model.use_rho=true"}:
            return label
    return None


def _seed_key(seed: str) -> tuple[int, str]:
    """Numeric order of seeds ("2" before "10"; an ensemble's "4+5+6" by its first)."""
    head = seed.split("+")[0]
    return (int(head) if head.isdigit() else -1, seed)


def _cell(values: list[float], fmt: str) -> str:
    if not values:
        return ""
    if len(values) == 1:
        return fmt.format(values[0])
    return f"{fmt.format(statistics.fmean(values))} ± {fmt.format(statistics.stdev(values))}"


def benchmark_table(
    title: str, path: Path, fmt: str, columns: tuple[str, ...], data_file: str
) -> list[str]:
    records = read_records(path) if path.exists() else []
    runs, values = index_records(records)
    by_label: dict[str, list[str]] = defaultdict(list)
    for run_id, r in runs.items():
        label = _label(configuration(r["overrides"]))
        if label is not None and r["epochs"] == "100":
            by_label[label].append(run_id)
    out = [f"#### {title}\n"]
    if not by_label:
        return out + ["No records yet.\n"]
    ids_all = [i for ids in by_label.values() for i in ids]
    cols = [c for c in columns if any((i, "model", c) in values for i in ids_all)]
    out.append("| configuration | runs (folds; seeds) | " + " | ".join(cols) + " |")
    out.append("|---|---|" + "---:|" * len(cols))
    for label, _ in CONFIGS:
        ids = by_label.get(label)
        if not ids:
            continue
        folds = sorted({runs[i]["fold"] or "–" for i in ids})
        seeds = sorted({runs[i]["seed"] for i in ids}, key=_seed_key)
        cells = []
        for c in cols:
            got = [i for i in ids if (i, "model", c) in values and (i, "ridge", c) in values]
            wins = sum(values[i, "model", c] < values[i, "ridge", c] for i in got)
            cells.append(f"{_cell([values[i, 'model', c] for i in got], fmt)} ({wins}/{len(got)})")
        where = f"{len(ids)} ({', '.join(folds)}; {', '.join(seeds)})"
        out.append(f"| {label} | {where} | " + " | ".join(cells) + " |")
    for metric, label in BASELINES:
        per_fold = baseline_per_fold(ids_all, runs, values, metric, cols)
        if per_fold:
            cells = [_cell([v[c] for v in per_fold.values() if c in v], fmt) for c in cols]
            n = len(per_fold)
            where = f"{n} folds" if n > 1 else "1 split"
            out.append(f"| {label} | {where} | " + " | ".join(cells) + " |")
    out.extend(_cv_ridge_row(data_file, cols, fmt))
    out.append("")
    out.append("Cells: mean ± std over the runs (runs below ridge of their own fold / runs).\n")
    return out


def _cv_ridge_row(data_file: str, cols: list[str], fmt: str) -> list[str]:
    """The CV-weight ridge baseline of ``data_file`` (one record per fold) as a table row;
    ×1e-5 m² in the records, converted to the benchmark's unit by ``_UNIT_FACTOR``."""
    if not CV_RIDGE.exists():
        return []
    rows = [r for r in read_records(CV_RIDGE) if f"data={data_file} " in r["overrides"] + " "]
    if not rows:
        return []
    factor = _UNIT_FACTOR.get(data_file, 1.0)
    per_fold: dict[str, dict[str, float]] = defaultdict(dict)
    for r in rows:
        per_fold[r["fold"]][r["resolution"]] = float(r["value"]) * factor
    cells = [_cell([v[c] for v in per_fold.values() if c in v], fmt) for c in cols]
    where = f"{len(per_fold)} folds" if len(per_fold) > 1 else "1 split"
    return [f"| {CV_RIDGE_LABEL} | {where} | " + " | ".join(cells) + " |"]


RIDGE_OPTIONS = ROOT / "docs" / "results" / "recommended" / "ridge_options_runs.csv"
OPTION_TABLE_TITLES = {
    "ict_coma_folds.h5": "COMA-like ICT, the 6 folds' validation (val_*) and test subjects, "
    "ridge part alone, ×1e-5 m²",
    "ict_face_coma.h5": "ICT in-distribution split, ridge part alone, ×1e-5 m²",
    "ict_ood.h5": "ICT-FaceKit, 100 identities: validation (val_full) and test (full) splits, "
    "ridge part alone, cm²",
    "synthetic.h5": "embedded default: validation (val_full) and test (full) splits, ridge "
    "part alone, ×1e-5 m²",
}
RIDGE_OPTION_LABELS = (
    ("model.pi.transform=inv_sqrt model.pi.remeshed_rows=false model.pi.per_component=false",
     "**λ^-1/2 (the preset)**"),
    ("model.pi.transform=log model.pi.remeshed_rows=false model.pi.per_component=false",
     "log λ"),
    ("model.pi.transform=none model.pi.remeshed_rows=false model.pi.per_component=false",
     "raw λ"),
    ("model.pi.transform=inv_sqrt model.pi.remeshed_rows=true model.pi.per_component=false",
     "λ^-1/2, re-meshed training spectra as extra rows"),
    ("model.pi.transform=inv_sqrt model.pi.remeshed_rows=false model.pi.per_component=true",
     "λ^-1/2, one weight per latent coordinate"),
    ("model.pi.transform=inv_sqrt model.pi.remeshed_rows=false model.pi.per_component=false "
     "model.latent_dim=60", "λ^-1/2, 60 PCA components (not 30)"),
    ("model.pi.transform=inv_sqrt model.pi.remeshed_rows=false model.pi.per_component=false "
     "model.latent_dim=80", "λ^-1/2, 80 PCA components (not 30)"),
)  # fmt: skip


def ridge_options_table(data_file: str, title: str, fmt: str) -> list[str]:
    """The ridge part's options (ridge_options.py records of ``data_file``): mean ± std over
    the folds per column, validation columns first; in each validation cell the folds on
    which the option is at or below the preset's choice (the first option)."""
    if not RIDGE_OPTIONS.exists():
        return []
    records = [r for r in read_records(RIDGE_OPTIONS) if f"data={data_file} " in r["overrides"]]
    if not records:
        return []
    table: dict[str, dict[str, dict[str, float]]] = defaultdict(lambda: defaultdict(dict))
    for r in records:
        option = r["overrides"].split(f"data={data_file} ", 1)[1]
        table[option][r["resolution"]][r["fold"]] = float(r["value"]) * _UNIT_FACTOR.get(
            data_file, 1.0
        )
    preset = table[RIDGE_OPTION_LABELS[0][0]]
    order = [f"{prefix}{c}" for prefix in ("val_", "") for c in RESOLUTIONS]
    cols = [c for c in order if c in preset]
    out = [f"#### {title}\n", "| π's ridge part | " + " | ".join(cols) + " |",
           "|---|" + "---:|" * len(cols)]  # fmt: skip
    for option, label in RIDGE_OPTION_LABELS:
        if option not in table:
            continue
        cells = []
        for c in cols:
            per_fold = table[option][c]
            cell = _cell(list(per_fold.values()), fmt)
            if c.startswith("val_") and len(per_fold) > 1 and option != RIDGE_OPTION_LABELS[0][0]:
                ok = sum(v <= preset[c][f] for f, v in per_fold.items())
                cell += f" ({ok}/{len(per_fold)})"
            cells.append(cell)
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    out.append("")
    return out


# ×1e-5 m² (the records) → the benchmark's unit: the ICT file's shift tables are in cm².
_UNIT_FACTOR = {"ict_ood.h5": 0.1}


def block() -> str:
    lines = [BEGIN, ""]
    for title, path, fmt, columns, data_file in BENCHMARKS:
        lines += benchmark_table(title, path, fmt, columns, data_file)
    for _, _, fmt, _, data_file in BENCHMARKS:
        lines += ridge_options_table(
            data_file,
            f"Choosing the ridge part's options: {OPTION_TABLE_TITLES[data_file]}",
            fmt,
        )
    return "\n".join(lines + [END])


def committed_block(text: str) -> str | None:
    a, b = text.find(BEGIN), text.find(END)
    return None if a < 0 or b < 0 else text[a : b + len(END)]


def main(argv: list[str]) -> int:
    if argv and argv[0] == "--update":
        text = DOC.read_text()
        old = committed_block(text)
        DOC.write_text(
            text.replace(old, block()) if old else text.rstrip() + "\n\n" + block() + "\n"
        )
        return 0
    print(block())
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
