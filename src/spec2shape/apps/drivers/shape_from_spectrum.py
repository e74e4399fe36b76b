"""Driver of ``app=shape_from_spectrum``: D(π(λ)) of a mesh, an eigenvalue file or a test
shape (super-resolution), with the NN baseline and, for test shapes, the ground truth.
"""

from __future__ import annotations

from omegaconf import DictConfig

from spec2shape.apps.drivers.common import Context, distance, input_panel, mse
from spec2shape.apps.shape_from_spectrum import spectral_error, super_resolve
from spec2shape.evaluation.baselines import nearest_neighbor_spectrum
from spec2shape.evaluation.render import Panel, plot_spectra, render_panels
from spec2shape.runs.inputs import load_shape


def run_shape_from_spectrum(ctx: Context, cfg: DictConfig) -> dict:
    """Application 1: D(π(λ)) of a mesh / eigenvalues / test shape (super-resolution)."""
    s = ctx.spectrum(cfg.input, cfg.get("decimate"))
    res = super_resolve(ctx.model, s.evals, ctx.faces, ctx.data.settings)
    mode = ctx.run.mode
    truth = ctx.data.vertices[s.row] if s.row is not None else None
    if cfg.get("truth"):
        truth = load_shape(cfg.truth, "mesh", ctx.data.vertices.shape[1], ctx.data)[0]
    nn_row = int(
        ctx.data.rows("train")[nearest_neighbor_spectrum(ctx.data.train_evals(), s.evals[None])[0]]
    )
    nn_shape = ctx.data.vertices[nn_row]
    if s.vertices is not None:
        ctx.out.mesh("input", s.vertices, s.faces)
    ctx.out.mesh("result", res["vertices"], ctx.faces)
    ctx.out.mesh("nn_baseline", nn_shape, ctx.data.faces)
    numbers = {
        "input": s.name,
        "input_vertices": None if s.vertices is None else len(s.vertices),
        "output_vertices": len(res["vertices"]),
        "spectral_error_rho": res["error_rho"],
        "spectral_error_fem": res["error_fem"],
        "spectral_error_nn": spectral_error(ctx.data.evals[nn_row], s.evals),
        "nn_baseline_row": nn_row,
    }
    panels = [p for p in [input_panel(f"input ({s.name})", s)] if p]
    if truth is not None:
        numbers["shape_error"] = mse(res["vertices"], truth, mode)
        numbers["shape_error_nn"] = mse(nn_shape, truth, "mesh")
        panels += [
            Panel(
                f"D(π(λ)) err {numbers['shape_error']:.3g}",
                res["vertices"],
                ctx.faces,
                distance(res["vertices"], truth, mode),
            ),
            Panel(
                f"NN baseline err {numbers['shape_error_nn']:.3g}",
                nn_shape,
                ctx.data.faces,
                distance(nn_shape, truth, "mesh"),
            ),
            Panel("ground truth", truth, ctx.data.faces),
        ]
    else:
        panels += [
            Panel("D(π(λ))", res["vertices"], ctx.faces),
            Panel("NN baseline", nn_shape, ctx.data.faces),
        ]
    render_panels(ctx.out.path("panel.png"), panels, up=ctx.up)
    plot_spectra(
        ctx.out.path("spectra.png"),
        {
            "input λ": s.evals,
            "ρ(E(D(π(λ))))": res["rho"],
            "FEM of D(π(λ))": res["fem"],
            "NN baseline": ctx.data.evals[nn_row],
        },
    )
    return numbers
