"""Results tables (Markdown) generated from the committed per-run records.

    python docs/results/ict_coma/tables.py docs/results/ict_coma/runs.csv [more.csv ...]
    python docs/results/ict_coma/tables.py --update docs/results/ict_coma/README.md \
        docs/results/ict_coma/runs.csv

Records are written by the ``record`` callback (``callbacks=[default,evaluation,record]``,
spec2shape.evaluation.callbacks.record): one line per run × metric × resolution. A
configuration is a run's overrides without the seeds, the fold and the output paths; for
each, the model's D(π(λ)) error is the mean ± std (ddof 1) over its runs (folds × seeds) and
each training-free baseline (ridge, NN, mean shape, PCA-k floor: deterministic per fold) the
mean ± std over its folds. A second table gives the full-resolution error per fold, a third
the verdict: per configuration, resolution and baseline, on how many folds ours (averaged
over that fold's seeds) is lower, and the paired difference ours − baseline over the folds.
``--update`` rewrites the block between the markers in the given Markdown file
(``tests/test_run_record.py`` fails when a committed block differs from this output).
All errors ×1e-5 m², the paper's unit.
"""

from __future__ import annotations

import os
import re
import statistics
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "src"))

from spec2shape.evaluation.callbacks.record import read_records  # noqa: E402

BEGIN = "<!-- tables.py: begin (generated from {sources}; do not edit by hand) -->"
END = "<!-- tables.py: end -->"
# Overrides that do not change the configuration (each run differs in them).
_IGNORED = re.compile(
    r"^(\+{0,2}|~)(seed|data\.seed|data\.fold|hydra\.|paths\.|callbacks\.record\.)"
)
BASELINES = (
    ("ridge", "Ridge λ → X (weight chosen on the fold's val subject)"),
    ("nn_spectrum", "NN (spectrum)"),
    ("mean_shape", "Training mean shape"),
    ("pca_floor", "PCA-k floor (linear autoencoder of the code size; full only)"),
)


def configuration(overrides: str) -> str:
    kept = [o for o in overrides.split() if not _IGNORED.match(o)]
    return " ".join(sorted(kept)) or "(defaults)"


def _res_key(col: str) -> tuple[int, int]:
    if col == "full":
        return (0, 0)
    digits = re.findall(r"\d+", col)
    return (1, -int(digits[0]) if digits else 0)


def _fmt(values: list[float]) -> str:
    if not values:
        return ""
    mean = statistics.fmean(values)
    if len(values) == 1:
        return f"{mean:.2f}"
    return f"{mean:.2f} ± {statistics.stdev(values):.2f}"


def _fold_label(rec: dict) -> str:
    fold = rec["fold"] if rec["fold"] != "" else "–"
    ident = rec["test_identity"]
    return f"{fold} (test id {ident})" if ident != "" else str(fold)


def tables(paths: list[str | Path]) -> str:
    """The Markdown tables of the records in ``paths`` (one string, ends with a newline)."""
    records = [r for p in paths for r in read_records(p) if r["unit"] == "1e-5 m2"]
    if not records:
        return "No records yet.\n"
    runs: dict[str, dict] = {}
    values: dict[tuple[str, str, str], float] = {}
    for r in records:
        runs.setdefault(r["run_id"], r)
        values[r["run_id"], r["metric"], r["resolution"]] = float(r["value"])
    by_config: dict[str, list[str]] = defaultdict(list)
    for run_id, r in runs.items():
        by_config[configuration(r["overrides"])].append(run_id)
    cols = sorted({res for (_, _, res) in values}, key=_res_key)
    out = []
    for config in sorted(by_config):
        ids = by_config[config]
        folds = sorted({runs[i]["fold"] for i in ids}, key=lambda f: (f == "", f))
        seeds = sorted({runs[i]["seed"] for i in ids})
        commits = sorted({runs[i]["commit"][:7] + ("+dirty" if runs[i]["dirty"] == "true" else "")
                          for i in ids})  # fmt: skip
        out.append(f"#### `{config}`\n")
        out.append(
            f"{len(ids)} runs: folds {', '.join(f or '–' for f in folds)}; seeds "
            f"{', '.join(seeds)}; commits {', '.join(commits)}; epochs "
            f"{', '.join(sorted({runs[i]['epochs'] for i in ids}))}.\n"
        )
        out.append("| method | n | " + " | ".join(cols) + " |")
        out.append("|---|---:|" + "---:|" * len(cols))
        cells = [_fmt([values[i, "model", c] for i in ids if (i, "model", c) in values])
                 for c in cols]  # fmt: skip
        out.append(f"| Ours D(π(λ)) | {len(ids)} runs | " + " | ".join(cells) + " |")
        for metric, label in BASELINES:
            per_fold: dict[str, dict[str, float]] = defaultdict(dict)
            for i in ids:
                for c in cols:
                    if (i, metric, c) in values:
                        per_fold[runs[i]["fold"]].setdefault(c, values[i, metric, c])
            if not per_fold:
                continue
            cells = [_fmt([v[c] for v in per_fold.values() if c in v]) for c in cols]
            out.append(f"| {label} | {len(per_fold)} folds | " + " | ".join(cells) + " |")
        out.append("")
    # Per fold, full resolution.
    configs = sorted(by_config)
    fold_rows: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    labels: dict[str, str] = {}
    for n, config in enumerate(configs):
        for i in by_config[config]:
            f = runs[i]["fold"]
            labels[f] = _fold_label(runs[i])
            if (i, "model", "full") in values:
                fold_rows[f][f"c{n}"].append(values[i, "model", "full"])
            for metric, _ in BASELINES[:3]:
                if (i, metric, "full") in values and not fold_rows[f][metric]:
                    fold_rows[f][metric].append(values[i, metric, "full"])
    out.append("Full resolution per fold (mean over the seeds of each configuration):\n")
    heads = [f"config {n + 1}" for n in range(len(configs))] + ["ridge", "NN", "mean shape"]
    out.append("| fold | " + " | ".join(heads) + " |")
    out.append("|---|" + "---:|" * len(heads))
    keys = [f"c{n}" for n in range(len(configs))] + [m for m, _ in BASELINES[:3]]
    for f in sorted(fold_rows, key=lambda f: (f == "", int(f) if f.isdigit() else f)):
        out.append(f"| {labels[f]} | " + " | ".join(_fmt(fold_rows[f][k]) for k in keys) + " |")
    out.append("")
    out.extend(_verdict(configs, by_config, runs, values, cols))
    out.extend(f"config {n + 1} = `{c}`" + ("  " if n + 1 < len(configs) else "")
               for n, c in enumerate(configs))  # fmt: skip
    return "\n".join(out) + "\n"


def _verdict(configs, by_config, runs, values, cols) -> list[str]:
    """Per configuration and resolution, against each training-free baseline: on how many
    folds ours (mean over that fold's seeds) is lower, and the paired difference ours −
    baseline over the folds (mean ± std)."""
    out = [
        "Verdict per configuration: folds where ours is lower than the baseline / folds, and "
        "the paired difference ours − baseline over the folds (mean ± std; < 0: ours better):\n"
    ]
    out.append("| config | baseline | " + " | ".join(cols) + " |")
    out.append("|---|---|" + "---:|" * len(cols))
    for n, config in enumerate(configs):
        folds = sorted({runs[i]["fold"] for i in by_config[config]})
        for metric, name in (("ridge", "ridge"), ("nn_spectrum", "NN"), ("mean_shape", "mean")):
            cells = []
            for c in cols:
                diffs = []
                for fold in folds:
                    ids = [i for i in by_config[config] if runs[i]["fold"] == fold]
                    ours = [values[i, "model", c] for i in ids if (i, "model", c) in values]
                    base = [values[i, metric, c] for i in ids if (i, metric, c) in values]
                    if ours and base:
                        diffs.append(statistics.fmean(ours) - base[0])
                wins = sum(d < 0 for d in diffs)
                cells.append(f"{wins}/{len(diffs)} ({_fmt(diffs)})" if diffs else "")
            out.append(f"| {n + 1} | {name} | " + " | ".join(cells) + " |")
    out.append("")
    return out


def block(paths: list[str | Path], relative_to: str | Path | None = None) -> str:
    """The generated block (markers included); the sources are named relative to
    ``relative_to`` (the Markdown file's folder)."""
    base = Path(relative_to).resolve() if relative_to is not None else Path.cwd()
    sources = ", ".join(os.path.relpath(Path(p).resolve(), base) for p in paths)
    return BEGIN.format(sources=sources) + "\n\n" + tables(paths) + "\n" + END


def committed_block(markdown: str) -> str | None:
    """The generated block of a Markdown text (markers included), or None."""
    m = re.search(r"<!-- tables\.py: begin .*?" + re.escape(END), markdown, flags=re.S)
    return m.group(0) if m else None


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 2
    if argv[0] == "--update":
        doc, paths = Path(argv[1]), argv[2:]
        text = doc.read_text()
        old = committed_block(text)
        new = block(paths, relative_to=doc.parent)
        doc.write_text(text.replace(old, new) if old else text.rstrip("\n") + "\n\n" + new + "\n")
        return 0
    print(tables(argv), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
