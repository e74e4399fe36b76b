"""Driver of ``app=exploration``: bilinear grids (latent or eigenvalue space) over four inputs
and a path between two.
"""

from __future__ import annotations

import numpy as np
from omegaconf import DictConfig

from spec2shape.apps import exploration
from spec2shape.apps.drivers.common import Context, input_panel
from spec2shape.apps.shape_from_spectrum import decode_spectrum
from spec2shape.errors import InputError
from spec2shape.evaluation.render import Panel, plot_spectra, render_panels


def run_exploration(ctx: Context, cfg: DictConfig) -> dict:
    """Application 3: bilinear grids (latent, eigenvalues) of four inputs, a two-shape path."""
    if len(cfg.inputs) != 4:
        raise InputError(
            f"app.inputs needs 4 shapes/spectra (the grid corners), got {len(cfg.inputs)}."
        )
    hp = getattr(ctx.model, "hparams", {})
    n_vertices = hp.get("n_vertices") or (int(ctx.faces.max()) + 1 if ctx.faces is not None else 0)
    exploration.check_grid_memory(
        int(cfg.n), n_vertices, hp.get("dim") or 3, max(hp.get("latent_dim") or 0, ctx.k)
    )  # before any input is read or any grid allocated
    dec = list(cfg.get("decimate") or [None] * 4)
    spectra = [ctx.spectrum(spec, d, "app.inputs") for spec, d in zip(cfg.inputs, dec, strict=True)]
    lam = np.stack([s.evals for s in spectra])
    corners = decode_spectrum(ctx.model, lam)
    numbers = {"inputs": [s.name for s in spectra]}
    for space in cfg.spaces:
        grid = exploration.explore_grid(ctx.model, lam, int(cfg.n), space)
        n = grid.shape[0]
        for i in range(n):
            for j in range(n):
                ctx.out.mesh(f"grid_{space}/r{i}_c{j}", grid[i, j], ctx.faces)
        idx = [(0, 0), (0, n - 1), (n - 1, 0), (n - 1, n - 1)]
        numbers[f"corner_max_deviation_{space}"] = float(
            max(np.abs(grid[a, b] - corners[c]).max() for c, (a, b) in enumerate(idx))
        )
        panels = [Panel(f"({i},{j})", grid[i, j], ctx.faces) for i in range(n) for j in range(n)]
        render_panels(
            ctx.out.path(f"grid_{space}.png"),
            panels,
            ncols=n,
            title=f"bilinear interpolation in {space} space",
            panel_size=1.8,
            up=ctx.up,
        )
    path = exploration.explore_path(ctx.model, lam[0], lam[1], int(cfg.path_steps), "latent")
    for t, shape in enumerate(path):
        ctx.out.mesh(f"path/step{t}", shape, ctx.faces)
    render_panels(
        ctx.out.path("path.png"),
        [Panel(f"t={t / (len(path) - 1):.2f}", x, ctx.faces) for t, x in enumerate(path)],
        title="linear path in latent space",
        panel_size=1.8,
        up=ctx.up,
    )
    inputs = [p for s in spectra if (p := input_panel(s.name, s))]
    if inputs:
        render_panels(ctx.out.path("inputs.png"), inputs, title="grid corners (inputs)", up=ctx.up)
    plot_spectra(ctx.out.path("spectra.png"), {s.name: s.evals for s in spectra})
    return numbers
