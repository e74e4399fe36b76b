"""Merge the results of several runs (several seeds per configuration) into the paper's
Table 1, Table 2 and Fig. 11, with the paper's numbers beside ours.

Each run directory holds what the evaluation callbacks wrote (anywhere below it):
``shape_from_spectrum.csv`` (rows ``model``, ``nn_spectrum``, ``ridge``, ``mean_shape``, one
column per resolution,
raw errors in the data's squared length unit) with ``shape_from_spectrum.json`` (``k``,
``use_rho``, ``dataset``, ``length_unit``), optionally ``spectrum_curves_summary.csv``
(Fig. 11), the saved Hydra config (``.hydra/config.yaml``: ``seed``, ``model.*``,
``trainer.max_epochs``) and the TensorBoard events with the encoder gradient norms
(``train/grad_encoder/*``).

* Runs are grouped by configuration (k, ρ, encoder, epochs, the options that differ from
  the defaults, α); a cell is mean ± sample std over the group's seeds (std needs ≥ 2
  seeds) — a claim needs ≥ 3. Runs that differ in α are rows of their own, labelled with
  their α where it is not the report's most frequent one (an α ablation beside the
  experiment's α), never averaged as seeds.
* **Table 1** — "Ours" (ρ, k = ``table1_k``), "Ours without ρ", and the baselines over the
  "Ours" seeds: "NN" (nearest-neighbour spectrum), "Ridge λ → X" (fitted on train, weight
  chosen on val) and "Training mean shape" (runs that wrote them); **Table 2** — Ours and
  ridge for every k; **Fig. 11** — mean total
  spectrum error per method and point-cloud test set; **gradient ratios** — median over the
  logged steps of ‖∂(αℓ_ρ)/∂θ_E‖ / ‖∂ℓ_X/∂θ_E‖ (and π).
* Units: errors are converted to m² with the ``length_unit`` the results file records
  (older results: the dataset file's; ``length_unit_m`` where neither says), and printed at
  one power-of-ten scale chosen from the values (×1e-5 m² for faces, like the paper); the
  paper's rows (``evaluation.paper``) are in m².
"""

from __future__ import annotations

import csv
import glob
import json
import logging
import math
import os
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from spec2shape.data.schema import length_unit_metres
from spec2shape.errors import InputError
from spec2shape.evaluation import paper
from spec2shape.evaluation.tables import (
    RESULTS_CSV,
    RESULTS_JSON,
    choose_scale,
    find_results_csv,
    format_markdown_table,
    read_results_csv,
    resolution_columns,
    resolution_of,
)
from spec2shape.run_dir import RunDir

__all__ = [
    "RunResult",
    "find_runs",
    "load_run",
    "aggregate",
    "table1",
    "table2",
    "fig11",
    "gradient_ratios",
    "write_report",
]

log = logging.getLogger(__name__)


@dataclass
class RunResult:
    """One run's shape-from-spectrum table.

    Attributes
    ----------
    path : Path
        Directory the CSV was found in.
    k : int
        Number of eigenvalues the model was trained with.
    use_rho : bool
        Whether the model has the ρ block.
    rows : dict
        Row name (``"model"``, ``"nn_spectrum"``, ...) → {column → raw error}.
    columns : list of str
        Resolution columns in file order (``"full"`` first).
    """

    path: Path
    k: int
    use_rho: bool
    rows: dict[str, dict[str, float]]
    columns: list[str] = field(default_factory=list)
    seed: int | None = None
    epochs: int | None = None
    encoder: str = ""
    variant: str = ""
    alpha: float | None = None
    length_unit_m: float | None = None
    curves: dict[tuple[str, str], float] = field(default_factory=dict)
    grad_ratios: dict[str, float] = field(default_factory=dict)

    @property
    def config(self) -> tuple:
        """What seeds of one configuration share: (k, ρ, encoder, epochs, variant, α)."""
        return (self.k, self.use_rho, self.encoder, self.epochs, self.variant, self.alpha)


def _hydra_cfg(path: Path) -> dict:
    """The config (unresolved) of the run that ``path`` belongs to (:meth:`RunDir.of`), or {}."""
    run = RunDir.of(path)
    if run is None:
        return {}
    return OmegaConf.to_container(OmegaConf.load(run.config_path), resolve=False)


def load_run(run_dir: str | os.PathLike, length_unit_m: float | None = None) -> RunResult:
    """Load one run's results (the CSV may sit anywhere below ``run_dir``).

    The errors' length unit is the ``length_unit`` recorded in ``shape_from_spectrum.json``
    (results written before it was recorded: the run's dataset file's). ``length_unit_m``
    (metres per data unit) is used when neither declares one; with none of them the errors
    stay in the data's units (``length_unit_m`` None on the result).

    Raises
    ------
    ValueError
        No results CSV, several of them (ambiguous), or k unknown.
    """
    csv_path = find_results_csv(run_dir)
    columns, rows = read_results_csv(csv_path)
    meta: dict = {}
    json_path = csv_path.with_name(RESULTS_JSON)
    if json_path.is_file():
        meta = json.loads(json_path.read_text())
    cfg = _hydra_cfg(csv_path.parent)
    model_cfg = cfg.get("model") or {}
    if meta.get("k") is None or meta.get("use_rho") is None:
        meta.setdefault("k", model_cfg.get("k"))
        meta.setdefault("use_rho", model_cfg.get("use_rho", True))
    if meta.get("k") is None:
        raise InputError(
            f"{csv_path}: the number of eigenvalues k is unknown (no 'k' in {RESULTS_JSON} and "
            "no model.k in a .hydra/config.yaml above it); re-run the evaluation."
        )
    if "length_unit" in meta:
        unit_m = None if meta["length_unit"] is None else length_unit_metres(meta["length_unit"])
    else:
        log.info(
            "%s records no length_unit (written before it did): reading it from the dataset "
            "file %s",
            json_path,
            meta.get("dataset"),
        )
        unit_m = _dataset_unit_m(meta.get("dataset"))
    if unit_m is None:
        unit_m = None if length_unit_m is None else float(length_unit_m)
    epochs = (cfg.get("trainer") or {}).get("max_epochs")
    encoder = str((model_cfg.get("encoder") or {}).get("_target_", "")).rsplit(".", 1)[-1]
    result = RunResult(
        path=csv_path.parent,
        k=int(meta["k"]),
        use_rho=bool(meta["use_rho"]),
        rows=rows,
        columns=columns,
        seed=cfg.get("seed"),
        epochs=int(epochs) if isinstance(epochs, int) else None,
        encoder=encoder,
        variant=_variant(model_cfg),
        alpha=_float_or_none(model_cfg.get("alpha")),
        length_unit_m=unit_m,
    )
    summary = csv_path.with_name("spectrum_curves_summary.csv")
    if summary.is_file():
        with open(summary, newline="") as fh:
            for rec in csv.DictReader(fh):
                result.curves[rec["test_set"], rec["method"]] = float(rec["mean_total_error"])
    result.grad_ratios = _grad_ratios(csv_path.parent.parent)
    return result


def _variant(model_cfg: dict) -> str:
    """Label of the options that differ from the reproduction defaults ("" = defaults)."""
    parts = []
    raw_rho = model_cfg.get("standardize_spectrum") is False
    raw_x = model_cfg.get("shape_normalization") == "unit"
    keras_bn = (model_cfg.get("pi") or {}).get("bn_momentum") == 0.01
    if raw_rho and raw_x and keras_bn:
        parts.append("authors' parametrisation")  # model=mesh_mlp_authors / pointnet_authors
    else:
        parts += [
            label
            for flag, label in (
                (raw_rho, "raw ρ output"),
                (raw_x, "raw metres into E"),
                (keras_bn, "Keras batch norm"),
            )
            if flag
        ]
    if model_cfg.get("detach_latent"):
        parts.append("ρ, π detached from E")
    if model_cfg.get("loss_reduction") == "mean":
        parts.append("mean reduction")
    if model_cfg.get("objective_unit", "m") is None:
        parts.append("objective in data units")
    return ", ".join(parts)


def _float_or_none(value) -> float | None:
    try:
        return float(value)
    except (TypeError, ValueError):  # absent, or an unresolved interpolation
        return None


def name_differing_alphas(runs: Sequence[RunResult]) -> None:
    """Where the runs of one report differ in α, name it in the variant of the runs whose α
    is not the most frequent one (the reference, e.g. an experiment's α beside an α
    ablation), so that they form rows of their own instead of being averaged with the
    reference runs as if they were seeds of one configuration. In place."""
    counts = Counter(r.alpha for r in runs if r.alpha is not None)
    if len(counts) < 2:
        return
    reference = counts.most_common(1)[0][0]
    for r in runs:
        if r.alpha is not None and r.alpha != reference:
            r.variant = ", ".join(filter(None, (r.variant, f"α = {r.alpha:g}")))


def _dataset_unit_m(path) -> float | None:
    """Metres per length unit of a dataset file, None if unknown (missing file/attribute)."""
    if not path or not Path(path).is_file():
        return None
    from spec2shape.data.store import open_dataset

    with open_dataset(path) as ds:
        return None if ds.length_unit is None else length_unit_metres(ds.length_unit)


def _grad_ratios(run_dir: Path) -> dict[str, float]:
    """Median over the logged steps of ``train/grad_encoder/{pi,rho}_over_recon`` (the
    TensorBoard events below ``run_dir``); {} when none were logged."""
    events = sorted(run_dir.rglob("events.out.tfevents.*"))
    if not events:
        return {}
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    values: dict[str, list[float]] = {}
    for event in events:
        acc = EventAccumulator(str(event), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags().get("scalars", []):
            if tag.startswith("train/grad_encoder/"):
                name = tag.rsplit("/", 1)[-1]
                values.setdefault(name, []).extend(e.value for e in acc.Scalars(tag))
    return {name: float(np.median(v)) for name, v in values.items() if v}


def find_runs(patterns: Iterable[str]) -> list[Path]:
    """Expand run directories / glob patterns (``multirun/2024-01-01/12-00-00/*``).

    A pattern that matches nothing raises ``ValueError``.
    """
    found: list[Path] = []
    for pattern in patterns:
        matches = sorted(glob.glob(os.path.expanduser(str(pattern)), recursive=True))
        matches = [m for m in matches if Path(m).is_dir() or Path(m).name == RESULTS_CSV]
        if not matches:
            raise InputError(f"runs: {pattern!r} matches no directory; check the path or glob.")
        found.extend(Path(m) for m in matches)
    return list(dict.fromkeys(found))


def _merged_columns(runs: Sequence[RunResult]) -> list[str]:
    variants = sorted({c for r in runs for c in r.columns if c != "full"})
    return resolution_columns(variants)


def aggregate(values: Sequence[float]) -> tuple[float, float]:
    """(mean, sample std) of the finite values; std is NaN with fewer than 2 values."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return (math.nan, math.nan)
    if v.size < 2:
        return (float(v.mean()), math.nan)
    # Equal values (a deterministic baseline repeated per seed) have std 0 exactly, not the
    # rounding noise of subtracting their mean.
    return (float(v.mean()), 0.0 if np.all(v == v[0]) else float(v.std(ddof=1)))


def _row(runs: Sequence[RunResult], row: str, columns: Sequence[str]) -> dict[str, tuple]:
    return {c: aggregate([r.rows.get(row, {}).get(c, math.nan) for r in runs]) for c in columns}


def _group(runs: Sequence[RunResult], what: str) -> list[RunResult]:
    """The runs of one configuration; an error if they differ in epochs or encoder."""
    configs = {r.config for r in runs}
    if len(configs) > 1:
        raise InputError(
            f"report: the runs for {what} differ in configuration (k, ρ, encoder, epochs, "
            "options) "
            f"{sorted(map(str, configs))}; a table compares one epoch count per configuration."
        )
    return list(runs)


def _seeds(runs: Sequence[RunResult]) -> str:
    return f"n={len(runs)}"


# Baseline rows of shape_from_spectrum.csv → Table 1 labels (ridge / mean shape only in runs
# evaluated since they were added).
BASELINE_LABELS = {
    "nn_spectrum": "NN",
    "ridge": "Ridge λ → X",
    "mean_shape": "Training mean shape",
}


def _baseline_rows(runs: Sequence[RunResult], columns: Sequence[str]) -> dict[str, dict]:
    return {
        f"{label} ({_seeds(runs)})": _row(runs, key, columns)
        for key, label in BASELINE_LABELS.items()
        if key == "nn_spectrum" or any(key in r.rows for r in runs)
    }


def _paper_rows(table: dict, columns: Sequence[str], labels: dict) -> dict[str, dict]:
    """The paper's values aligned to our columns by vertex count."""
    out = {}
    for key, label in labels.items():
        by_res = table.get(key, {})
        values = {c: by_res[resolution_of(c)] for c in columns if resolution_of(c) in by_res}
        if values:
            out[f"{label} [paper, COMA]"] = values
    return out


def table1(runs: Sequence[RunResult], k: int = 30) -> tuple[list[str], dict[str, dict]]:
    """Table 1: Ours / Ours without ρ / NN at ``k`` eigenvalues (mean ± std over seeds),
    then the paper's rows.

    Raises
    ------
    ValueError
        No run with ``k`` eigenvalues, or runs of one row with different configurations.
    """
    at_k = [r for r in runs if r.k == k and r.encoder != "PointNetEncoder"]
    if not at_k:
        raise InputError(
            f"table 1: no mesh run with k={k} among {len(runs)} runs (k found: "
            f"{sorted({r.k for r in runs})}); pass table1_k=<one of them>."
        )
    ours = _group([r for r in at_k if r.use_rho and not r.variant], f"k={k} with ρ")
    no_rho = _group([r for r in at_k if not r.use_rho and not r.variant], f"k={k} without ρ")
    columns = _merged_columns(at_k)
    rows: dict[str, dict] = {}
    if ours:
        rows[f"Ours ({_seeds(ours)})"] = _row(ours, "model", columns)
    for variant in sorted({r.variant for r in at_k if r.variant}):
        for use_rho in (True, False):
            group = [r for r in at_k if r.variant == variant and r.use_rho == use_rho]
            if group:
                name = "Ours" if use_rho else "Ours without ρ"
                rows[f"{name}, {variant} ({_seeds(group)})"] = _row(group, "model", columns)
    if no_rho:
        rows[f"Ours without ρ ({_seeds(no_rho)})"] = _row(no_rho, "model", columns)
    rows.update(_baseline_rows(ours or no_rho, columns))
    labels = {name: name for name in paper.TABLE1}
    rows.update(_paper_rows(paper.TABLE1, columns, labels))
    return columns, rows


def table2(runs: Sequence[RunResult]) -> tuple[list[str], dict[str, dict]]:
    """Table 2: our mesh model with ρ for every k (mean ± std over seeds), then the paper's."""
    with_rho = [r for r in runs if r.use_rho and r.encoder != "PointNetEncoder" and not r.variant]
    if not with_rho:
        raise InputError("table 2: no mesh run with ρ (model.use_rho=true) was given.")
    ks = sorted({r.k for r in with_rho})
    columns = _merged_columns(with_rho)
    rows = {}
    for k in ks:
        group = _group([r for r in with_rho if r.k == k], f"k={k} with ρ")
        rows[f"Ours, k={k} ({_seeds(group)})"] = _row(group, "model", columns)
        if any("ridge" in r.rows for r in group):
            rows[f"Ridge λ → X, k={k} ({_seeds(group)})"] = _row(group, "ridge", columns)
    rows.update(_paper_rows(paper.TABLE2, columns, {k: f"k={k}" for k in ks}))
    return columns, rows


FIG11_LABELS = {
    "ours": "Ours ρ(E(X))",
    "nn_latent": "NN (latent)",
    "local_triangulation": "local triangulation (Clarenz et al.)",
    "belkin": "Belkin et al. 2009",
}


def fig11(runs: Sequence[RunResult]) -> tuple[list[str], dict[str, dict]]:
    """Fig. 11 legend values: mean total spectrum error per method and point-cloud test set
    (mean ± std over the runs that computed the curves), beside the paper's faces values."""
    with_curves = [r for r in runs if r.curves]
    if not with_curves:
        raise InputError("fig. 11: no run holds spectrum_curves_summary.csv.")
    sets = sorted({s for r in with_curves for s, _ in r.curves}, reverse=True)
    methods = [m for m in FIG11_LABELS if any(m == mm for r in with_curves for _, mm in r.curves)]
    columns = [f"{s}" for s in sets] + [f"paper {s}" for s in sets]
    rows = {}
    for method in methods:
        values = {
            s: aggregate([r.curves.get((s, method), math.nan) for r in with_curves]) for s in sets
        }
        values.update({f"paper {s}": paper.FIG11[method].get(s, math.nan) for s in sets})
        encoders = sorted({r.encoder for r in with_curves})
        label = f"{FIG11_LABELS[method]} ({', '.join(encoders)}, n={len(with_curves)})"
        rows[label] = values
    return columns, rows


def gradient_ratios(runs: Sequence[RunResult]) -> dict[str, dict[str, tuple]]:
    """Per configuration: mean ± std over seeds of each run's median encoder gradient ratio."""
    out: dict[str, dict[str, tuple]] = {}
    for config in sorted({r.config for r in runs}, key=str):
        group = [r for r in runs if r.config == config and r.grad_ratios]
        if not group:
            continue
        k, use_rho, encoder, epochs, variant, _ = config
        label = f"{encoder or 'model'}, k={k}, ρ={'yes' if use_rho else 'no'}"
        label += f", {variant}" if variant else ""
        label += f", {epochs} epochs (n={len(group)})"
        names = sorted({n for r in group for n in r.grad_ratios if n.endswith("_over_recon")})
        out[label] = {n: aggregate([r.grad_ratios.get(n, math.nan) for r in group]) for n in names}
    return out


def _all_values(rows: dict[str, dict]) -> list[float]:
    return [v[0] if isinstance(v, tuple) else v for vals in rows.values() for v in vals.values()]


def _scale_label(scale: float) -> str:
    return "" if scale == 1 else f"×1e{-round(math.log10(scale))} "


def write_report(
    runs: Sequence[str | os.PathLike],
    out_dir: str | os.PathLike,
    *,
    table1_k: int = 30,
    length_unit_m: float | None = None,
) -> dict[str, Path]:
    """Load ``runs`` (directories or globs), write Tables 1, 2, Fig. 11 and the gradient
    ratios as CSV (raw values; mean and std columns) + one Markdown report.

    Returns
    -------
    dict
        ``{"table1_csv", "table2_csv", "fig11_csv", "report_md"}`` → written paths (a table
        is skipped, with a note in the Markdown, when the runs cannot fill it).
    """
    dirs = find_runs([str(r) for r in runs])
    results = [load_run(d, length_unit_m) for d in dirs]
    name_differing_alphas(results)
    units = {r.length_unit_m for r in results}
    if len(units) > 1:
        raise InputError(
            f"report: the runs' datasets have different length units {sorted(map(str, units))}; "
            "report one dataset at a time."
        )
    unit_m = units.pop() if units else None
    unit = "data units²" if unit_m is None else "m²"
    if unit_m is not None:
        # Squared distances scale with the square of the length unit.
        for r in results:
            r.rows = {m: {c: v * unit_m**2 for c, v in vals.items()} for m, vals in r.rows.items()}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    md = [
        "# Results across runs",
        "",
        "Runs: "
        + ", ".join(
            f"`{r.path.parent}` (k={r.k}, ρ={'yes' if r.use_rho else 'no'}, seed={r.seed}, "
            f"epochs={r.epochs})"
            for r in results
        ),
        "",
        f"Cells: mean ± sample std over seeds (n = number of seeds). Rows marked [paper, COMA] "
        f"are {paper.PAPER_SOURCE}: another dataset, shown for the ordering and the scale.",
        "",
    ]
    shape_tables = (
        (
            "table1",
            f"## Table 1: ours vs. no-ρ vs. NN (k={table1_k})",
            lambda: table1(results, table1_k),
        ),
        ("table2", "## Table 2: number of eigenvalues k", lambda: table2(results)),
    )
    for name, title, build in shape_tables:
        try:
            columns, rows = build()
        except ValueError as err:
            log.warning("%s skipped: %s", name, err)
            md += [title, "", f"_Not available: {err}_", ""]
            continue
        written[f"{name}_csv"] = _write_aggregate_csv(out / f"{name}.csv", columns, rows)
        # From every row printed (the paper's too), so no row reads 0.00 (tables._number).
        scale = choose_scale(_all_values(rows))
        md += [
            title,
            "",
            f"Shape-from-spectrum error, {_scale_label(scale)}{unit} (mean over test shapes of "
            "the mean squared vertex distance to the full-resolution ground truth).",
            "",
            format_markdown_table(columns, rows, scale=scale),
            "",
        ]
    try:
        columns, rows = fig11(results)
        written["fig11_csv"] = _write_aggregate_csv(out / "fig11.csv", columns, rows)
        md += [
            "## Fig. 11: spectrum from point clouds (mean total error Σ_i |λ̂_i − λ_i| / λ_i)",
            "",
            format_markdown_table(columns, rows, scale=1.0),
            "",
        ]
    except ValueError as err:
        md += ["## Fig. 11", "", f"_Not available: {err}_", ""]
    ratios = gradient_ratios(results)
    if ratios:
        names = sorted({n for v in ratios.values() for n in v})
        md += [
            "## Encoder gradient ratios (median over logged steps; mean ± std over seeds)",
            "",
            "| configuration | "
            + " | ".join(f"‖∇ α·ℓ_{n.split('_')[0]}‖ / ‖∇ ℓ_X‖" for n in names)
            + " |",
            "|---|" + "---:|" * len(names),
        ]
        for label, vals in ratios.items():
            cells = [_ratio_cell(vals.get(n)) for n in names]
            md.append(f"| {label} | " + " | ".join(cells) + " |")
        md.append("")
    report = out / "report.md"
    report.write_text("\n".join(md))
    written["report_md"] = report
    return written


def _ratio_cell(value) -> str:
    if value is None or math.isnan(value[0]):
        return "–"
    mean, std = value
    return f"{mean:.3g}" + ("" if math.isnan(std) else f" ± {std:.2g}")


def _write_aggregate_csv(path: Path, columns: Sequence[str], rows: dict[str, dict]) -> Path:
    """CSV with ``<column>`` (mean) and ``<column>_std`` for aggregated cells, raw units."""
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["method", *[x for c in columns for x in (c, f"{c}_std")]])
        for name, values in rows.items():
            cells = []
            for c in columns:
                v = values.get(c, math.nan)
                mean, std = v if isinstance(v, tuple) else (v, math.nan)
                cells += ["" if math.isnan(x) else repr(float(x)) for x in (mean, std)]
            writer.writerow([name, *cells])
    return path
