"""Driver of ``app=style_transfer``: Eq. 8 over a pose shape and a style spectrum, and the
quantitative evaluation over test pairs where the dataset gives a ground truth.
"""

from __future__ import annotations

import numpy as np
from omegaconf import DictConfig

from spec2shape.spectral import mesh_spectrum

from ...runs.inputs import load_shape, load_spectrum
from .. import style_eval, style_transfer
from ..render import Panel, plot_curves, plot_spectra, render_panels
from ..shape_from_spectrum import spectral_error
from .common import Context, distance, input_panel, mse, set_if


def run_style_transfer(ctx: Context, cfg: DictConfig) -> dict:
    """Application 2: Eq. 8, and the quantitative synthetic evaluation over pairs."""
    options = {key: cfg[key] for key in ("w", "steps", "lr", "weighting", "optimizer")}
    numbers: dict = {"options": options}
    if cfg.get("style") is not None and cfg.get("pose") is not None:
        style = ctx.spectrum(cfg.style, cfg.get("decimate"), "app.style")
        pose, pose_faces, pose_name = load_shape(
            cfg.pose, ctx.run.mode, ctx.data.vertices.shape[1], ctx.data
        )
        res = style_transfer.style_transfer(ctx.model, style.evals, pose, **options)
        fem = ctx.fem(res.vertices)
        pose_fem = (
            None
            if pose_faces is None
            else mesh_spectrum(
                pose, pose_faces, k=ctx.k, order=ctx.data.order, normalize=ctx.data.normalize
            )
        )
        pose_spec = pose_fem if pose_fem is not None else res.pose_rho
        numbers.update(
            {
                "style": style.name,
                "pose": pose_name,
                "distance_style_to_pose": spectral_error(pose_spec, style.evals),
                "distance_style_to_result_rho": spectral_error(res.rho, style.evals),
                "objective_start": res.objective[0],
                "objective_end": res.objective[-1],
            }
        )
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
        rows = (
            style.row,
            load_spectrum(cfg.pose, ctx.k, ctx.data).row
            if str(cfg.pose).startswith("test:")
            else None,
        )
        if None not in rows and ctx.data.attrs.get("generator") == style_eval.GENERATOR:
            truth = style_eval.synthetic_tube(ctx.data, *rows)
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
        render_panels(ctx.out.path("panel.png"), panels)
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
    n_pairs = int(cfg.get("evaluate_pairs") or 0)
    if n_pairs:
        ev = style_eval.evaluate_style_transfer(
            ctx.model, ctx.data, n_pairs, seed=int(cfg.seed), **options
        )
        numbers["synthetic_evaluation"] = {"n_pairs": n_pairs, **ev["summary"]}
        ctx.out.array("evaluation_pairs", ev["pairs"])
        per = ev["per_pair"]
        names = [n for n in per if n.startswith("shape_error/")]
        curves = {n.split("/")[1]: (np.arange(1, n_pairs + 1), np.sort(per[n])) for n in names}
        plot_curves(
            ctx.out.path("evaluation_shape_errors.png"),
            curves,
            "pair (sorted)",
            "mean squared vertex error",
            logy=True,
        )
    return numbers
