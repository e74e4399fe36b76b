"""Driver of ``app=style_transfer``: Eq. 8 over a pose shape and a style spectrum, and the
evaluation against exact ground truth over triples where the dataset stores its generating
factors (:mod:`spec2shape.apps.style_eval`), with the w trade-off curve.
"""

from __future__ import annotations

import csv
import logging

import numpy as np
from omegaconf import DictConfig

from spec2shape.apps import style_eval, style_transfer
from spec2shape.apps.drivers.common import Context, distance, input_panel, mse, set_if
from spec2shape.apps.ground_truth import factor_model
from spec2shape.apps.shape_from_spectrum import spectral_error
from spec2shape.errors import InputError
from spec2shape.evaluation.render import Panel, plot_curves, plot_spectra, render_panels
from spec2shape.runs.inputs import load_shape, load_spectrum

log = logging.getLogger(__name__)

OPTIONS = ("w", "steps", "lr", "weighting", "optimizer", "tol", "window", "init", "spectrum")
OPTIONS += ("fem_order",)


def run_style_transfer(ctx: Context, cfg: DictConfig) -> dict:
    """Application 2: Eq. 8, and the ground-truth evaluation over triples."""
    options = {key: cfg[key] for key in OPTIONS if key in cfg}
    numbers: dict = {"options": dict(options)}
    if options.get("spectrum") == "fem":
        options["faces"] = ctx.faces  # None for point-cloud models: refused by style_transfer
    if cfg.get("style") is not None and cfg.get("pose") is not None:
        numbers.update(_one_pair(ctx, cfg, options))
    n_pairs = int(cfg.get("evaluate_pairs") or 0)
    if n_pairs:
        numbers["evaluation"] = _evaluate(ctx, cfg, options, n_pairs)
    return numbers


def _one_pair(ctx: Context, cfg: DictConfig, options: dict) -> dict:
    style = ctx.spectrum(cfg.style, cfg.get("decimate"), "app.style")
    pose, pose_faces, pose_name = load_shape(
        cfg.pose, ctx.run.mode, ctx.data.vertices.shape[1], ctx.data
    )
    res = style_transfer.style_transfer(ctx.model, style.evals, pose, **options)
    fem = ctx.fem(res.vertices)
    pose_fem = None if pose_faces is None else ctx.run.spectrum(pose, pose_faces, source=pose_name)
    pose_spec = pose_fem if pose_fem is not None else res.pose_rho
    numbers = {
        "style": style.name,
        "pose": pose_name,
        "distance_style_to_pose": spectral_error(pose_spec, style.evals),
        "distance_style_to_result_rho": spectral_error(res.rho, style.evals),
        "objective_start": res.objective[0],
        "objective_end": res.final_objective,
        "steps": res.steps,
        "stop": res.stop,
    }
    set_if(
        numbers,
        "distance_style_to_result_fem",
        None if fem is None else spectral_error(fem, style.evals),
    )
    ctx.out.mesh("result", res.vertices, ctx.faces)
    ctx.out.mesh("pose", pose, pose_faces)
    if style.vertices is not None:
        ctx.out.mesh("style", style.vertices, style.faces)
    truth = None
    pose_row = (
        load_spectrum(cfg.pose, ctx.k, ctx.data).row if str(cfg.pose).startswith("test:") else None
    )
    if style.row is not None and pose_row is not None:
        try:
            truth = factor_model(ctx.data).shape(style.row, pose_row)
        except InputError as err:  # no factors: the pair runs without a ground truth
            log.info("no ground truth for this pair: %s", err)
    if truth is not None:
        ctx.out.mesh("ground_truth", truth, ctx.data.faces)
        numbers["shape_error"] = mse(res.vertices, truth, ctx.run.mode)
        numbers["shape_error_pose_input"] = mse(pose, truth, ctx.run.mode)
    panels = [p for p in [input_panel(f"style ({style.name})", style)] if p]
    panels.append(Panel(f"pose ({pose_name})", pose, pose_faces))
    panels.append(
        Panel(
            "result D(v*)",
            res.vertices,
            ctx.faces,
            None if truth is None else distance(res.vertices, truth, "mesh"),
        )
    )
    if truth is not None:
        panels.append(Panel("ground truth", truth, ctx.data.faces))
    render_panels(ctx.out.path("panel.png"), panels, up=ctx.up)
    plot_spectra(
        ctx.out.path("spectra.png"),
        {"style λ": style.evals, "pose": pose_spec, "ρ(v*)": res.rho, "FEM of D(v*)": fem},
    )
    plot_curves(
        ctx.out.path("objective.png"),
        {"Eq. 8": (np.arange(len(res.objective)), res.objective)},
        "step",
        "objective",
        logy=True,
    )
    return numbers


def _evaluate(ctx: Context, cfg: DictConfig, options: dict, n_pairs: int) -> dict:
    if ctx.run.mode != "mesh":
        raise InputError(
            f"{ctx.run.ckpt_path}: app.evaluate_pairs needs a mesh checkpoint (the ground truth is "
            "compared vertex by vertex); this one reads point clouds."
        )
    splits = list(cfg.get("evaluate_splits") or ["test"])
    fm = factor_model(ctx.data)  # refuses a dataset without factors, naming what is missing
    triples = style_eval.draw_triples(
        fm, n_pairs, splits, int(cfg.seed), str(cfg.get("evaluate_select") or "signal")
    )
    fem = bool(cfg.get("evaluate_fem", True))
    ev = style_eval.evaluate_style_transfer(
        ctx.model, ctx.data, triples=triples, fem=fem, **options
    )
    per, summary = ev["per_triple"], ev["summary"]
    ctx.out.array("evaluation_triples", ev["triples"])
    _write_csv(
        ctx.out.path("evaluation_per_triple.csv"),
        {
            "style_row": ev["triples"][:, 0],
            "pose_row": ev["triples"][:, 1],
            **per,
            "stop": ev["stop"],
        },
    )
    curves = {
        n.split("/")[1]: (np.arange(1, len(triples) + 1), np.sort(per[n]))
        for n in per
        if n.startswith("shape_error/")
    }
    plot_curves(
        ctx.out.path("evaluation_shape_errors.png"),
        curves,
        "triple (sorted by error)",
        "mean squared vertex error to the ground truth",
        logy=True,
    )
    _evaluation_panel(ctx, ev)
    text = format_summary(summary, fm.family, splits)
    ctx.out.path("evaluation_summary.txt").write_text(text + "\n")
    log.info("style transfer against exact ground truth:\n%s", text)
    out = {"family": fm.family, "splits": splits, "n_pairs": len(triples), **summary}
    ws = list(cfg.get("w_curve") or [])
    if ws:
        out["w_curve"] = _w_curve(ctx, triples, ws, options, fem, summary)
    return out


def format_summary(summary: dict, family: str, splits) -> str:
    """The printed table: mean ± std of every shape error and the result's win counts."""
    n = summary["n_triples"]
    lines = [f"{n} triples ({family}, splits {list(splits)}), mean squared vertex error to truth:"]
    for name in ["result", *style_eval.BASELINES, "autoencoder_limit"]:
        s = summary[f"shape_error/{name}"]
        wins = summary["wins"].get(name)
        won = "" if wins is None else f"   result better on {wins}/{n}"
        lines.append(
            f"  {name:22s} {s['mean']:.4g} ± {s['std']:.3g} (median {s['median']:.3g}){won}"
        )
    lines.append(f"  result better than all baselines on {summary['wins']['all_baselines']}/{n}")
    lines.append(
        f"  result closer to the truth than to the style shape on "
        f"{summary['closer_to_truth_than_to_style_shape']}/{n}"
    )
    ratio = summary["signal_over_autoencoder_error"]
    lines.append(
        f"  signal / D(E(truth)) error: pose {ratio['pose']:.3g}, style {ratio['style']:.3g} "
        f"(pose signal {summary['signal/pose']['mean']:.3g}, style signal "
        f"{summary['signal/style']['mean']:.3g})"
    )
    lines.append(
        f"  optimiser: {summary['steps']['mean']:.0f} steps on average, stop {summary['stop']}"
    )
    return "\n".join(lines)


def _evaluation_panel(ctx: Context, ev: dict, rows: int = 3) -> None:
    """Pose, style, truth, result and D(π(λ_s)) for the triples of largest pose signal; the
    colour scale ends at the 99th percentile of the distances shown (a few chin vertices
    would otherwise make every face look alike)."""
    per = ev["per_triple"]
    pick = np.argsort(-per["signal/pose"])[:rows]
    panels = []
    data = ctx.data
    for i in pick:
        s, p = ev["triples"][i]
        truth = ev["truth"][i]
        sfs = ev["baseline_shapes"]["shape_from_spectrum"][i]
        panels += [
            Panel(f"pose (row {p})", data.vertices[p], data.faces),
            Panel(f"style (row {s})", data.vertices[s], data.faces),
            Panel("ground truth", truth, data.faces),
            Panel(
                f"result D(v*): {per['shape_error/result'][i]:.3g}",
                ev["result"][i],
                data.faces,
                distance(ev["result"][i], truth, "mesh"),
            ),
            Panel(
                f"D(π(λ_style)): {per['shape_error/shape_from_spectrum'][i]:.3g}",
                sfs,
                data.faces,
                distance(sfs, truth, "mesh"),
            ),
        ]
    shown = np.concatenate([p.values for p in panels if p.values is not None])
    render_panels(
        ctx.out.path("evaluation_panel.png"),
        panels,
        ncols=5,
        panel_size=3.6,
        up=ctx.up,
        vmax=float(np.percentile(shown, 99)),
        value_label="distance to ground truth (clipped at the 99th percentile)",
    )


def _w_curve(ctx: Context, triples, ws, options: dict, fem: bool, summary: dict) -> dict:
    rest = {k: v for k, v in options.items() if k != "w"}
    curve = style_eval.w_curve(ctx.model, ctx.data, triples, ws, fem=fem, **rest)
    _write_csv(ctx.out.path("w_curve.csv"), curve)
    x = curve["w"]
    flat = {  # the baselines do not depend on w: drawn as flat lines
        f"{name} (w-independent)": (x, np.full(len(x), summary[f"shape_error/{name}"]["mean"]))
        for name in ("pose_input", "shape_from_spectrum", "nn_baseline", "autoencoder_limit")
    }
    plot_curves(
        ctx.out.path("w_curve_shape_error.png"),
        {"result D(v*)": (x, curve["shape_error"]), **flat},
        "w",
        "mean squared vertex error to the ground truth",
        logy=True,
        logx=True,
    )
    spectral = {"ρ(v*)": (x, curve["spectral_distance_rho"])}
    if "spectral_distance_fem" in curve:
        spectral["FEM of D(v*)"] = (x, curve["spectral_distance_fem"])
    plot_curves(
        ctx.out.path("w_curve_spectral_distance.png"),
        spectral,
        "w",
        "Σ|Δλ|/λ to the style spectrum",
        logy=True,
        logx=True,
    )
    return curve


def _write_csv(path, columns: dict) -> None:
    names = list(columns)
    values = [np.asarray(columns[n]) for n in names]
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(names)
        for row in zip(*values, strict=True):
            writer.writerow([v if isinstance(v, str) else f"{float(v):.6g}" for v in row])
