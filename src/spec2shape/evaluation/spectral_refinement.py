"""Table 1's optimisation rows: isospectralization, the hybrid and latent refinement.

For each test shape ``s`` and input resolution (column ``full`` or a variant such as
``res500``) the target is the spectrum ``μ`` of that input mesh and the ground truth the
full-resolution shape ``s`` (the super-resolution protocol of Table 1). Methods:

* ``ours`` — ``D(π(μ))``, one forward pass (timed as the median of 5);
* ``iso_mean`` — isospectralization (:func:`spec2shape.baselines.isospectralize`) of the
  training mean shape on the decoder's full-resolution template;
* ``iso_hybrid`` — the same started from ``D(π(μ))`` (its time includes the forward pass);
* ``latent`` — test-time latent refinement (:func:`spec2shape.baselines.latent_refinement.
  refine_latent`) from ``π(μ)``.

Discretisation. The targets are cubic-FEM spectra, the optimisers use the linear lumped
FEM (the authors' discretisation, ~10× cheaper per step); on a 2,020-vertex face the two
differ by < 0.1 % at λ_1..λ_10 but by −1.2 % at λ_20 and −3.7 % at λ_30, a bias that an
optimiser would "correct" by distorting the shape. With ``correct_discretisation`` (default)
each optimiser's target is ``μ ⊙ λ_P1(X₀) / λ_P3(X₀)`` for its initial shape ``X₀``
(one cubic and one linear solve per start): the misfit is then zero exactly when the
optimiser's own spectrum moved by as much as the cubic one must, to first order.

Every method deforms the same full-resolution template, so all errors are the paper's
shape error (mean over vertices of the squared distance to the ground truth, data units²)
with no correspondence step. Per-(shape, column, method) records are appended to a JSON-lines
file as soon as they are computed (flushed and fsynced; a torn last line from a kill is cut
off on the next start), so a killed run continues where it stopped: :func:`run_refinement`
skips the keys already present.
"""

from __future__ import annotations

import json
import logging
import os
import statistics
import time
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import torch

from spec2shape.baselines.isospectralization import IsospectralizationConfig, isospectralize
from spec2shape.baselines.latent_refinement import refine_latent
from spec2shape.errors import InputError
from spec2shape.evaluation.tables import format_markdown_table, write_table
from spec2shape.spectral.api import mesh_spectrum
from spec2shape.spectral.autograd import fem_eigenvalues

__all__ = [
    "METHODS",
    "PAPER_TABLE1",
    "ResultLog",
    "refinement_inputs",
    "pick_shapes",
    "recomputed_inputs",
    "run_refinement",
    "summarize",
    "summarize_runs",
    "write_refinement_report",
]

log = logging.getLogger(__name__)

METHODS = ("ours", "iso_mean", "iso_hybrid", "latent")


class ResultLog:
    """Append-only JSON-lines store of per-(shape, column, method) records.

    Parameters
    ----------
    path : path-like
        Created (with its folder) when missing. A last line without its newline (a run
        killed mid-write) is removed when the file is opened.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.records: list[dict] = []
        if self.path.exists():
            raw = self.path.read_bytes()
            keep = raw[: raw.rfind(b"\n") + 1]
            if len(keep) < len(raw):
                log.warning(
                    "%s: dropping a torn last record (%d bytes)", self.path, len(raw) - len(keep)
                )
                with open(self.path, "r+b") as fh:
                    fh.truncate(len(keep))
            for i, line in enumerate(keep.decode().splitlines()):
                try:
                    self.records.append(json.loads(line))
                except json.JSONDecodeError as err:
                    raise InputError(
                        f"{self.path}: line {i + 1} is not JSON ({err}); the file is not a "
                        "result log of run_refinement — move it away or pass another path."
                    ) from err

    @staticmethod
    def key(record: dict) -> tuple:
        return int(record["shape"]), str(record["column"]), str(record["method"])

    def done(self) -> set[tuple]:
        return {self.key(r) for r in self.records}

    def append(self, record: dict) -> None:
        with open(self.path, "a") as fh:
            fh.write(json.dumps(record) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        self.records.append(record)


def refinement_inputs(dm, shapes: Sequence[int]) -> dict:
    """Targets and ground truths of the chosen test shapes from a set-up datamodule.

    Parameters
    ----------
    dm : SpectralDataModule
        Mesh mode, set up (``Run.datamodule("test")``).
    shapes : sequence of int
        Dataset rows of test shapes (see ``dm.split_indices("test")``).

    Returns
    -------
    dict with ``faces`` (m, 3), ``mean_shape`` (n, 3) (training mean), ``truth``
    {row: (n, 3)} and ``targets`` {(row, column): (k,) μ}; columns ``full`` and every
    variant holding the row.
    """
    test = set(int(i) for i in dm.split_indices("test"))
    bad = [int(s) for s in shapes if int(s) not in test]
    if bad:
        raise InputError(f"refinement_inputs: rows {bad} are not test shapes of {dm.path}.")
    data = dm._datasets["test"]
    pos = {int(r): j for j, r in enumerate(dm.split_indices("test"))}
    truth, targets = {}, {}
    for s in shapes:
        item = data[pos[int(s)]]
        truth[int(s)] = np.asarray(item["vertices"], dtype=np.float64)
        targets[(int(s), "full")] = np.asarray(item["evals"], dtype=np.float64)
    for name, variant in dm.variants.items():
        for j, src in enumerate(variant.source_index):
            if int(src) in truth:
                targets[(int(src), name)] = np.asarray(variant.evals[j], dtype=np.float64)
    return {
        "faces": np.asarray(dm.faces, dtype=np.int64),
        "mean_shape": dm.train_shapes().astype(np.float64).mean(axis=0),
        "truth": truth,
        "targets": targets,
    }


def recomputed_inputs(path: str | os.PathLike, n_shapes: int, k: int) -> dict:
    """Like :func:`refinement_inputs`, from a dataset file's geometry, spectra recomputed.

    Reads the shapes, splits and variant meshes (``docs/dataset_format.md``) and computes
    the targets with :func:`~spec2shape.spectral.api.mesh_spectrum` (cubic FEM, as
    ``data_prep/compute_spectra.py`` does), so it works while the file's own spectra are
    still being computed. The shapes are ``n_shapes`` test rows evenly spaced over the
    sorted test split (:func:`pick_shapes`); the result also holds them under ``shapes``.
    """
    import h5py

    from spec2shape.data import open_dataset

    with open_dataset(path) as ds:
        shapes = pick_shapes(ds.split_indices("test"), n_shapes)
        faces = np.asarray(ds.load_faces(), dtype=np.int64)
        train = ds.split_indices("train")
        mean = np.mean([np.asarray(ds.vertices(int(i)), dtype=np.float64) for i in train], axis=0)
        truth = {s: np.asarray(ds.vertices(s), dtype=np.float64) for s in shapes}
    targets = {}
    for s, x in truth.items():
        targets[(s, "full")] = mesh_spectrum(x, faces, k=k, order=3)
    with h5py.File(path, "r") as fh:
        for name, g in fh.get("variants", {}).items():
            src = g["source_index"][()]
            vo, fo = g["vertex_offsets"][()], g["face_offsets"][()]
            for j in np.nonzero(np.isin(src, shapes))[0]:
                v = g["vertices"][vo[j] : vo[j + 1]].astype(np.float64)
                f = g["faces"][fo[j] : fo[j + 1]].astype(np.int64)
                targets[(int(src[j]), name)] = mesh_spectrum(v, f, k=k, order=3)
                log.info("target spectrum of shape %d, %s: done", int(src[j]), name)
    return {
        "faces": faces,
        "mean_shape": mean,
        "truth": truth,
        "targets": targets,
        "shapes": shapes,
    }


def pick_shapes(test_rows, n: int) -> list[int]:
    """``n`` rows evenly spaced over the sorted ``test_rows`` (a fixed, spread subset)."""
    test = np.sort(np.asarray(test_rows))
    pick = np.unique(np.linspace(0, test.size - 1, min(n, test.size)).round().astype(int))
    return [int(test[i]) for i in pick]


def _shape_error(x: np.ndarray, truth: np.ndarray) -> float:
    return float(((x - truth) ** 2).sum(axis=1).mean())


def _spectrum_error(lam: np.ndarray, mu: np.ndarray) -> float:
    """Σ_i |λ_i − μ_i| / μ_i (the paper's Fig. 11 measure)."""
    return float((np.abs(lam - mu) / mu).sum())


def _linear_target(mu, x0, faces, cfg, lam3=None) -> np.ndarray:
    """``μ ⊙ λ_P1(x0) / λ_P3(x0)``: the cubic target moved to the optimiser's discretisation."""
    lam1 = fem_eigenvalues(torch.as_tensor(x0), faces, mu.size, order=cfg.order, mass=cfg.mass)
    lam3 = mesh_spectrum(x0, faces, k=mu.size, order=3) if lam3 is None else lam3
    return mu * lam1.numpy() / lam3


def run_refinement(
    model,
    inputs: dict,
    out_path: str | os.PathLike,
    *,
    columns: Iterable[str],
    methods: Iterable[str] = METHODS,
    iso_config: IsospectralizationConfig | None = None,
    hybrid_config: IsospectralizationConfig | None = None,
    latent_steps: int = 50,
    latent_lr: float = 1e-2,
    spectrum_order: int | None = 3,
    correct_discretisation: bool = True,
) -> list[dict]:
    """Compute (or resume) every record of ``inputs``' shapes × ``columns`` × ``methods``.

    Parameters
    ----------
    model : SpectralAutoencoder or None
        Trained mesh model, eval mode (None when ``methods`` is only ``iso_mean``).
    inputs : dict
        From :func:`refinement_inputs` or :func:`recomputed_inputs`.
    out_path : path-like
        The JSON-lines :class:`ResultLog`; existing records are kept and skipped.
    columns : iterable of str
        ``"full"`` and/or variant names.
    methods : iterable of str
        Subset of :data:`METHODS`.
    iso_config : IsospectralizationConfig
        Settings of both isospectralization methods.
    hybrid_config : IsospectralizationConfig or None
        Other settings for ``iso_hybrid`` (e.g. a smaller step, matched to the network's
        error rather than the template's); None: ``iso_config``.
    latent_steps, latent_lr : int, float
        Settings of :func:`refine_latent`.
    spectrum_order : int or None
        FEM order of the recorded spectrum error of each result (None: not computed).
    correct_discretisation : bool
        Move the optimisers' targets to their discretisation (module docstring).

    Returns
    -------
    list of dict
        All records of the log (old and new). Fields: ``shape``, ``column``, ``method``,
        ``error`` (data units²), ``seconds``, ``spectrum_error`` and method extras.
    """
    methods = list(methods)
    unknown = set(methods) - set(METHODS)
    if unknown:
        raise InputError(f"run_refinement: unknown methods {sorted(unknown)}; use {METHODS}.")
    cfg = iso_config or IsospectralizationConfig()
    configs = {"iso_mean": cfg, "iso_hybrid": hybrid_config or cfg}
    store = ResultLog(out_path)
    done = store.done()
    faces = inputs["faces"]
    mean3 = None
    # Warm-up, so that one-off costs are not charged to the first record: the first Adam
    # construction imports torch's compiler stack (seconds), the first solve loads CHOLMOD.
    torch.optim.Adam([torch.zeros(1, requires_grad=True)])
    fem_eigenvalues(torch.as_tensor(inputs["mean_shape"]), faces, 2, order=cfg.order, mass=cfg.mass)
    for s in sorted(inputs["truth"]):
        truth = inputs["truth"][s]
        for column in columns:
            mu = inputs["targets"].get((s, column))
            if mu is None:
                log.warning("shape %d has no %r input; skipped", s, column)
                continue
            todo = [m for m in methods if (s, column, m) not in done]
            if not todo:
                continue
            needs_model = any(m != "iso_mean" for m in todo)
            if needs_model:
                mu_t = torch.as_tensor(mu[None], dtype=model.dtype)
                with torch.no_grad():
                    times = []
                    for _ in range(5):
                        t0 = time.perf_counter()
                        pred = model.shape_from_spectrum(mu_t)[0]
                        times.append(time.perf_counter() - t0)
                pred = pred.double().numpy()
                t_ours = statistics.median(times)
            lam3 = {}  # cubic spectra of the two possible starting shapes, computed once
            t_p3 = 0.0  # charged to the methods that start from D(π(μ)) when they use it
            if needs_model and (correct_discretisation or spectrum_order == 3):
                t0 = time.perf_counter()
                lam3["ours"] = mesh_spectrum(pred, faces, k=mu.size, order=3)
                t_p3 = (time.perf_counter() - t0) if correct_discretisation else 0.0
            if "iso_mean" in todo and (correct_discretisation or spectrum_order == 3):
                if mean3 is None:
                    mean3 = mesh_spectrum(inputs["mean_shape"], faces, k=mu.size, order=3)
                lam3["mean"] = mean3
            for method in todo:
                extra = {}
                if method == "ours":
                    x, seconds = pred, t_ours
                elif method in ("iso_mean", "iso_hybrid"):
                    init = inputs["mean_shape"] if method == "iso_mean" else pred
                    t0 = time.perf_counter()
                    goal = mu
                    if correct_discretisation:
                        key = "mean" if method == "iso_mean" else "ours"
                        goal = _linear_target(mu, init, faces, configs[method], lam3[key])
                    res = isospectralize(init, faces, goal, configs[method])
                    x = res.vertices
                    seconds = time.perf_counter() - t0
                    seconds += t_ours + t_p3 if method == "iso_hybrid" else 0.0
                    extra = {
                        "steps": len(res.history),
                        "restarts": res.restarts,
                        "spectral_start": res.history[0]["spectral"],
                        "spectral_end": res.history[-1]["spectral"],
                    }
                else:
                    t0 = time.perf_counter()
                    goal = mu
                    if correct_discretisation:
                        goal = _linear_target(mu, pred, faces, cfg, lam3["ours"])
                    res = refine_latent(model, goal, faces, steps=latent_steps, lr=latent_lr)
                    x, seconds = res.vertices, time.perf_counter() - t0 + t_p3
                    extra = {
                        "steps": latent_steps,
                        "misfit_start": res.misfits[0],
                        "misfit_end": min(res.misfits),
                    }
                record = {
                    "shape": s,
                    "column": column,
                    "method": method,
                    "error": _shape_error(x, truth),
                    "seconds": seconds,
                    **extra,
                }
                if spectrum_order is not None:
                    lam = (
                        lam3["ours"]
                        if method == "ours" and spectrum_order == 3
                        else mesh_spectrum(x, faces, k=mu.size, order=spectrum_order)
                    )
                    record["spectrum_error"] = _spectrum_error(lam, mu)
                store.append(record)
                log.info(
                    "shape %d %s %s: error %.4g, %.1f s",
                    s,
                    column,
                    method,
                    record["error"],
                    seconds,
                )
    return store.records


def summarize(records: Sequence[dict], columns: Sequence[str], field: str = "error") -> dict:
    """Mean of ``field`` per method and column over the shapes that have every method.

    Returns ``{method: {column: mean}}`` and, under ``"_count"``, ``{column: n_shapes}``:
    a column's means use only shapes for which all methods present in ``records`` exist,
    so the rows compare the same shapes.
    """
    methods = [m for m in METHODS if any(r["method"] == m for r in records)]
    by_key = {(r["shape"], r["column"], r["method"]): r for r in records}
    out: dict = {m: {} for m in methods}
    out["_count"] = {}
    for c in columns:
        shapes = sorted({r["shape"] for r in records if r["column"] == c})
        full = [s for s in shapes if all((s, c, m) in by_key for m in methods)]
        out["_count"][c] = len(full)
        for m in methods:
            vals = [by_key[(s, c, m)].get(field) for s in full]
            vals = [v for v in vals if v is not None]
            out[m][c] = float(np.mean(vals)) if vals else float("nan")
    return out


# Cosmo et al. on COMA as printed in the paper's Table 1 (×1e-5 m²; full resolution: "out of
# memory"), and the paper's own method in the same table, for printing beside ours.
PAPER_TABLE1 = {
    "paper: Cosmo et al. (COMA)": {"res1000": 16.4e-5, "res500": 7.11e-5, "res200": 4.08e-5},
    "paper: Ours (COMA)": {
        "full": 1.61e-5,
        "res1000": 1.62e-5,
        "res500": 1.71e-5,
        "res200": 2.13e-5,
    },
}
LABELS = {
    "ours": "Ours D(π(λ))",
    "iso_mean": "Isospectralization (mean-shape init)",
    "iso_hybrid": "Hybrid: isospectralization from D(π(λ))",
    "latent": "Latent refinement from π(λ)",
}


def summarize_runs(
    runs: Sequence[Sequence[dict]], columns: Sequence[str], field: str = "error"
) -> dict:
    """Mean ± sample std over runs (trained models, e.g. seeds) of :func:`summarize`'s means.

    Each run's means use its own shapes that have all of its methods; a method counts in the
    runs whose log holds it (``iso_mean`` does not depend on the network, so one run may be
    enough for it). Returns ``{method: {column: (mean, std)}}`` (std NaN for one run), plus
    ``"_count"`` (shapes per column, the smallest over runs) and ``"_runs"`` ({method: n}).
    """
    per_run = [summarize(r, columns, field) for r in runs]
    methods = [m for m in METHODS if any(m in s for s in per_run)]
    out: dict = {"_count": {}, "_runs": {}}
    for m in methods:
        have = [s[m] for s in per_run if m in s]
        out["_runs"][m] = len(have)
        out[m] = {}
        for c in columns:
            vals = np.array([h[c] for h in have], dtype=float)
            std = float(np.std(vals, ddof=1)) if vals.size > 1 else float("nan")
            out[m][c] = (float(np.mean(vals)), std)
    for c in columns:
        out["_count"][c] = min(s["_count"][c] for s in per_run)
    return out


def write_refinement_report(
    runs: Sequence[Sequence[dict]],
    out_dir: str | os.PathLike,
    columns: Sequence[str],
    *,
    length_unit_m: float,
    name: str = "isospectralization",
    header: str = "",
) -> Path:
    """Write ``<name>.md`` (errors ×1e-5 m², timings, the paper's rows) and ``<name>.csv``.

    ``runs`` holds one record list per trained model (seed); cells are mean ± std over the
    runs of each run's mean over shapes (:func:`summarize_runs`), and each row names its n.
    The CSV has one row per method with the mean error in m² per column, its ``_std``, then
    ``seconds_<column>`` (mean wall time per shape), ``spectrum_error_<column>``,
    ``n_<column>`` (shapes averaged) and ``runs``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    err = summarize_runs(runs, columns, "error")
    secs = summarize_runs(runs, columns, "seconds")
    spec = summarize_runs(runs, columns, "spectrum_error")
    counts, n_runs = err.pop("_count"), err.pop("_runs")
    for d in (secs, spec):
        d.pop("_count")
        d.pop("_runs")
    m2 = length_unit_m**2
    label = {m: f"{LABELS[m]} (n={n_runs[m]})" for m in err}
    table_rows = {label[m]: {c: (mu * m2, sd * m2) for c, (mu, sd) in err[m].items()} for m in err}
    table_rows.update(PAPER_TABLE1)
    csv_rows = {}
    for m in err:
        r = {c: err[m][c][0] * m2 for c in columns}
        r.update({f"{c}_std": err[m][c][1] * m2 for c in columns})
        r.update({f"seconds_{c}": secs[m][c][0] for c in columns})
        r.update({f"spectrum_error_{c}": spec[m][c][0] for c in columns})
        r.update({f"n_{c}": counts[c] for c in columns})
        r["runs"] = n_runs[m]
        csv_rows[LABELS[m]] = r
    csv_cols = [
        *columns,
        *(f"{c}_std" for c in columns),
        *(f"{p}_{c}" for p in ("seconds", "spectrum_error", "n") for c in columns),
        "runs",
    ]
    write_table(out / f"{name}.csv", csv_cols, csv_rows)

    def plain(d, fmt):
        head = "| method | " + " | ".join(columns) + " |"
        lines = [head, "|---|" + "---:|" * len(columns)]
        for m in d:
            cells = [fmt(d[m][c][0]) for c in columns]
            lines.append(f"| {label[m]} | " + " | ".join(cells) + " |")
        return "\n".join(lines)

    ours = secs.get("ours", {})
    speed = {
        m: {c: (secs[m][c][0] / ours[c][0] if c in ours else float("nan"),) for c in columns}
        for m in secs
    }
    text = [
        header.strip(),
        "",
        "## Shape from spectrum, ×1e-5 m² (mean over the shapes of the mean squared vertex "
        "distance to the full-resolution ground truth; mean ± std over the n trained models "
        "(seeds) of the mean over shapes)",
        "",
        format_markdown_table(columns, table_rows),
        "",
        "Shapes per column: "
        + ", ".join(f"{c}: {counts[c]}" for c in columns)
        + ". Paper rows are on COMA (the paper's full-resolution Cosmo et al. entry is "
        '"out of memory"), shown for scale.',
        "",
        "## Wall time per shape [s]",
        "",
        plain(secs, lambda v: f"{v:.3g}"),
        "",
        "## Time relative to D(π(λ)) (×)",
        "",
        plain(speed, lambda v: f"{v:.3g}"),
        "",
        "## Spectrum error of the result, Σ_i |λ_i − μ_i| / μ_i (cubic FEM, i = 1..k)",
        "",
        plain(spec, lambda v: f"{v:.3g}"),
        "",
    ]
    path = out / f"{name}.md"
    path.write_text("\n".join(text))
    return path
