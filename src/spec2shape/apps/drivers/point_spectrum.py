"""Driver of ``app=point_spectrum``: ρ(E(X)) of a point cloud beside the Belkin and
local-triangulation Laplacians.
"""

from __future__ import annotations

from omegaconf import DictConfig

from spec2shape.apps import point_spectrum
from spec2shape.apps.drivers.common import Context
from spec2shape.errors import InputError
from spec2shape.evaluation.render import Panel, plot_spectra, render_panels
from spec2shape.runs.inputs import load_shape, load_spectrum


def run_point_spectrum(ctx: Context, cfg: DictConfig) -> dict:
    """Application 5: ρ(E(X)) of a point cloud beside Belkin and local triangulation."""
    if ctx.run.mode != "points":
        raise InputError(
            f"app=point_spectrum needs a point-cloud (PointNet) checkpoint, {ctx.run.ckpt_path} "
            "is a mesh model; train one with model=pointnet data.mode=points."
        )
    pts, _, name = load_shape(cfg.input, "points", None, ctx.data)
    reference = None
    if str(cfg.input).startswith("test:"):
        reference = load_spectrum(cfg.input, ctx.k, ctx.data).evals
    if cfg.get("reference"):
        reference = load_spectrum(cfg.reference, ctx.k, ctx.data).evals
    res = point_spectrum.estimate_point_spectrum(
        ctx.model, pts, tuple(cfg.methods), reference, ctx.data.settings.normalize
    )
    ctx.out.mesh("points", pts)
    for method, ev in res["spectra"].items():
        if ev is not None:
            ctx.out.array(f"spectrum_{method}", ev)
    curves = {"reference (cubic FEM of the mesh)": reference, **res["spectra"]}
    plot_spectra(ctx.out.path("spectra.png"), curves, title=f"spectrum of {name}")
    render_panels(ctx.out.path("panel.png"), [Panel(name, pts)])
    return {"input": name, "n_points": len(pts), **res}
