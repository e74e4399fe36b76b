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


def index_records(records: list[dict]) -> tuple[dict[str, dict], dict]:
    """({run_id: its first record line}, {(run_id, metric, resolution): value})."""
    runs: dict[str, dict] = {}
    values: dict[tuple[str, str, str], float] = {}
    for r in records:
        runs.setdefault(r["run_id"], r)
        values[r["run_id"], r["metric"], r["resolution"]] = float(r["value"])
    return runs, values


def baseline_per_fold(ids, runs, values, metric: str, cols) -> dict[str, dict[str, float]]:
    """{fold: {resolution: value}} of a training-free baseline over the runs ``ids`` (the
    same on every run of a fold: the first run's value is taken)."""
    per_fold: dict[str, dict[str, float]] = defaultdict(dict)
    for i in ids:
        for c in cols:
            if (i, metric, c) in values:
                per_fold[runs[i]["fold"]].setdefault(c, values[i, metric, c])
    return per_fold


def tables(paths: list[str | Path]) -> str:
    """The Markdown tables of the records in ``paths`` (one string, ends with a newline)."""
    records = [r for p in paths for r in read_records(p) if r["unit"] == "1e-5 m2"]
    if not records:
        return "No records yet.\n"
    runs, values = index_records(records)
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
            per_fold = baseline_per_fold(ids, runs, values, metric, cols)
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
    out.extend(_alpha_sweep(by_config, runs, values, cols))
    out.extend(_claims(by_config, runs, values))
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


# The paper's Table 1 (COMA, ×1e-5 m²; ../shared/paper/REFERENCE.md) at full / 200 vertices.
PAPER = {"ours": (1.61, 2.13), "no_rho": (1.89, 2.42), "nn": (4.45, 2.65)}
_PRESETS = (("project's parametrisation", ()), ("authors' preset", ("model=mesh_mlp_authors",)))
_MODEL_KEYS = ("model=", "model.use_rho=", "model.alpha=", "model.pi.")


def _preset_config(by_config, preset: tuple[str, ...], rho: bool) -> str | None:
    """The fold configuration of the paper's model with ``preset`` and ρ on/off, at the
    experiment's α (no other model override), or None."""
    want = {*preset, f"model.use_rho={'true' if rho else 'false'}"}
    for config in by_config:
        model = {o for o in config.split() if o.startswith(_MODEL_KEYS)}
        if model == want and "data=ict_coma_folds" in config.split():
            return config
    return None


def _per_fold(ids, runs, values, metric: str, col: str) -> dict[str, float]:
    """{fold: mean over the fold's runs} of ``metric`` at ``col``."""
    by_fold: dict[str, list[float]] = defaultdict(list)
    for i in ids:
        if (i, metric, col) in values:
            by_fold[runs[i]["fold"]].append(values[i, metric, col])
    return {f: statistics.fmean(v) for f, v in by_fold.items()}


def _claims(by_config, runs, values) -> list[str]:
    """One verdict per paper claim and preset over the identity folds: the paper's number,
    ours (mean ± std over folds, each fold the mean of its seeds), the folds where the
    claim holds, the verdict (every fold: reproduced; more than half: direction only; else
    not reproduced) and the comparison it rests on."""
    out = [
        "Verdict per paper claim over the identity folds (the paper's Table 1, COMA, beside; "
        "ours: mean ± std over the folds, each fold the mean of its seeds; reproduced = holds "
        "on every fold, one-sided sign test p = 0.5^folds; direction only = on more than half):\n",
        "| claim | paper (full / 200 v) | preset | ours (full / 200 v) | holds on folds "
        "(full / 200 v) | verdict | rests on |",
        "|---|---|---|---|---|---|---|",
    ]

    def verdict(k: int, n: int) -> str:
        if n == 0:
            return "untested"
        if k == n:
            return f"reproduced (p = {0.5**n:.3f})"
        return "direction only" if k > n / 2 else "not reproduced"

    def pair(a: dict[str, float], b: dict[str, float]) -> tuple[int, int]:
        folds = sorted(set(a) & set(b))
        return sum(a[f] < b[f] for f in folds), len(folds)

    for name, preset in _PRESETS:
        rho, no_rho = (_preset_config(by_config, preset, r) for r in (True, False))
        if rho is None:
            continue
        ids = by_config[rho]
        ours = {c: _per_fold(ids, runs, values, "model", c) for c in ("full", "res200")}
        ours_txt = " / ".join(_fmt(list(ours[c].values())) for c in ("full", "res200"))
        rows = []
        nn = {c: _per_fold(ids, runs, values, "nn_spectrum", c) for c in ("full", "res200")}
        counts = [pair(ours[c], nn[c]) for c in ("full", "res200")]
        rows.append(("D(π(λ)) beats NN (spectrum)", "{} vs {} / {} vs {}".format(
            PAPER["ours"][0], PAPER["nn"][0], PAPER["ours"][1], PAPER["nn"][1]),
            counts, "the NN baseline of each fold"))  # fmt: skip
        if no_rho is not None:
            ids0 = by_config[no_rho]
            without = {c: _per_fold(ids0, runs, values, "model", c) for c in ("full", "res200")}
            counts = [pair(ours[c], without[c]) for c in ("full", "res200")]
            rows.append(("ρ improves shape from spectrum", "{} vs {} / {} vs {}".format(
                PAPER["ours"][0], PAPER["no_rho"][0], PAPER["ours"][1], PAPER["no_rho"][1]),
                counts, "the ablation model.use_rho=false, paired per fold"))  # fmt: skip
        coarse = pair(ours["full"], ours["res200"])
        rows.append(("coarser input, larger error", f"{PAPER['ours'][0]} → {PAPER['ours'][1]}",
                     [coarse, None], "the re-meshed 200-vertex test inputs"))  # fmt: skip
        ridge = {c: _per_fold(ids, runs, values, "ridge", c) for c in ("full", "res200")}
        counts = [pair(ours[c], ridge[c]) for c in ("full", "res200")]
        rows.append(("beats ridge λ → X (not in the paper)", "–", counts,
                     "the ridge baseline of each fold (weight on its val subject)"))  # fmt: skip
        for claim, paper, counts, rests in rows:
            held = " / ".join(f"{k}/{n}" for k, n in (c for c in counts if c is not None))
            verdicts = " / ".join(verdict(k, n) for k, n in (c for c in counts if c is not None))
            out.append(f"| {claim} | {paper} | {name} | {ours_txt} | {held} | {verdicts} | "
                       f"{rests} |")  # fmt: skip
    out.append("")
    return out


def _split_alpha(config: str) -> tuple[str, str | None]:
    """(the configuration without ``model.alpha=…``, that α or None)."""
    parts = config.split()
    alpha = [p.split("=", 1)[1] for p in parts if p.startswith("model.alpha=")]
    return " ".join(p for p in parts if not p.startswith("model.alpha=")), (alpha or [None])[0]


def _experiment_alpha() -> str:
    """model.alpha of conf/experiment/ict_coma_mesh.yaml (the runs without an α override)."""
    from omegaconf import OmegaConf

    return str(OmegaConf.load(ROOT / "conf/experiment/ict_coma_mesh.yaml").model.alpha)


def _alpha_sweep(by_config, runs, values, cols) -> list[str]:
    """Configurations that differ only in ``model.alpha``: per α, on the folds every α of that
    family ran, ours (mean over each fold's seeds) mean ± std over those folds, the folds where
    ours beats ridge, and — for ρ — the paired ρ − no-ρ difference at the same α."""
    families: dict[str, dict[str | None, list[str]]] = defaultdict(dict)
    for config, ids in by_config.items():
        rest, alpha = _split_alpha(config)
        families[rest][alpha] = ids
    families = {rest: a for rest, a in families.items() if len(a) > 1}
    if not families:
        return []
    default = _experiment_alpha()

    def per_fold(ids, metric, col, folds):
        out = {}
        for fold in folds:
            v = [values[i, metric, col] for i in ids if runs[i]["fold"] == fold
                 and (i, metric, col) in values]  # fmt: skip
            if v:
                out[fold] = statistics.fmean(v) if metric == "model" else v[0]
        return out

    out = [
        "α sweep (configurations that differ only in `model.alpha`; no override = the "
        f"experiment's {default}), on the folds where every α of the configuration ran: ours "
        "mean ± std over those folds; folds where ours < ridge; for ρ runs the paired "
        "difference ρ − no ρ at the same α over the same folds (mean ± std; folds where ρ is "
        "lower):\n"
    ]
    out.append("| configuration | α | folds | " + " | ".join(cols)
               + " | < ridge (full / " + cols[-1] + ") | ρ − no ρ (full) | ρ − no ρ ("
               + cols[-1] + ") |")  # fmt: skip
    out.append("|---|---|---|" + "---:|" * (len(cols) + 3))
    for rest in sorted(families):
        alphas = families[rest]
        folds = sorted(set.intersection(*({runs[i]["fold"] for i in ids}
                                          for ids in alphas.values())))  # fmt: skip
        partner = families.get(rest.replace("model.use_rho=true", "model.use_rho=false"))
        if "model.use_rho=true" not in rest:
            partner = None
        for alpha in sorted(alphas, key=lambda a: float(a if a is not None else default)):
            ids = alphas[alpha]
            cells = [_fmt(list(per_fold(ids, "model", c, folds).values())) for c in cols]
            wins = []
            for c in ("full", cols[-1]):
                ours, ridge = per_fold(ids, "model", c, folds), per_fold(ids, "ridge", c, folds)
                wins.append(f"{sum(ours[f] < ridge[f] for f in ours if f in ridge)}/{len(ours)}")
            paired = ["", ""]
            if partner is not None and alpha in partner:
                for n, c in enumerate(("full", cols[-1])):
                    a = per_fold(ids, "model", c, folds)
                    b = per_fold(partner[alpha], "model", c, folds)
                    d = [a[f] - b[f] for f in a if f in b]
                    paired[n] = f"{_fmt(d)} ({sum(x < 0 for x in d)}/{len(d)})" if d else ""
            label = alpha if alpha is not None else f"{default} (experiment)"
            out.append(f"| `{rest}` | {label} | {', '.join(folds)} | " + " | ".join(cells)
                       + f" | {' / '.join(wins)} | {paired[0]} | {paired[1]} |")  # fmt: skip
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
