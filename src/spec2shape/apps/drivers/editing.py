"""Driver of ``app=editing``: scale eigenvalue bands, decode D(π(μ)) and compare ρ(E(D(π(μ))))
and the recomputed FEM spectrum with the requested μ.
"""

from __future__ import annotations

import numpy as np
from omegaconf import DictConfig

from spec2shape.errors import InputError

from .. import editing
from ..render import Panel, plot_curves, plot_spectra, render_panels
from ..shape_from_spectrum import spectral_error
from .common import Context, set_if


def _bands(cfg: DictConfig, k: int) -> list:
    if cfg.get("preset"):
        preset = {"low_pass": editing.low_pass, "band_pass": editing.band_pass}.get(cfg.preset)
        if preset is None:
            raise InputError(f"app.preset must be low_pass or band_pass, got {cfg.preset!r}.")
        # gain: null → the preset's own default (0.8 low-pass, 1.2 band-pass).
        gain = {} if cfg.get("gain") is None else {"gain": float(cfg.gain)}
        return [preset(k, int(cfg.n), **gain)]
    return [tuple(b) for b in cfg.get("bands") or []]


def run_editing(ctx: Context, cfg: DictConfig) -> dict:
    """Application 4: scale eigenvalue bands, decode D(π(μ)), compare ρ(E(D(π(μ)))) with μ."""
    s = ctx.spectrum(cfg.input, cfg.get("decimate"))
    bands = _bands(cfg, ctx.k)
    base = editing.decode_edit(ctx.model, s.evals, [])
    edit = editing.decode_edit(ctx.model, s.evals, bands, order=cfg.order)
    fem = ctx.fem(edit["vertices"])
    ctx.out.mesh("unedited", base["vertices"], ctx.faces)
    ctx.out.mesh("edited", edit["vertices"], ctx.faces)
    numbers = {
        "input": s.name,
        "bands": [list(b) if isinstance(b, tuple) else [b.start, b.stop, b.gain] for b in bands],
        "mu": edit["mu"],
        "rho_of_result": edit["rho"],
        "error_rho_vs_mu": edit["error_rho"],
        "error_rho_vs_unedited": edit["error_unedited"],
        "max_displacement": float(
            np.linalg.norm(edit["vertices"] - base["vertices"], axis=1).max()
        ),
    }
    set_if(numbers, "error_fem_vs_mu", None if fem is None else spectral_error(fem, edit["mu"]))
    render_panels(
        ctx.out.path("panel.png"),
        [
            Panel("D(π(λ))", base["vertices"], ctx.faces),
            Panel(
                "D(π(μ)), displacement",
                edit["vertices"],
                ctx.faces,
                np.linalg.norm(edit["vertices"] - base["vertices"], axis=1),
            ),
        ],
        value_label="displacement from D(π(λ))",
    )
    plot_spectra(
        ctx.out.path("spectra.png"),
        {
            "λ": s.evals,
            "μ (edited)": edit["mu"],
            "ρ(E(D(π(μ))))": edit["rho"],
            "FEM of D(π(μ))": fem,
        },
    )
    gains = list(cfg.get("sweep_gains") or [])
    if gains and bands:
        first = bands[0] if isinstance(bands[0], editing.Band) else editing.Band(*bands[0])
        sel = slice(first.start - 1, first.stop)
        realised = {"ρ(E(D(π(μ))))": [], "FEM of D(π(μ))": []}
        for g in gains:
            e = editing.decode_edit(
                ctx.model, s.evals, [(first.start, first.stop, g)], order="keep"
            )
            f = ctx.fem(e["vertices"])
            realised["ρ(E(D(π(μ))))"].append(float(np.mean(e["rho"][sel] / base["rho"][sel])))
            realised["FEM of D(π(μ))"].append(
                np.nan if f is None else float(np.mean(f[sel] / ctx.fem(base["vertices"])[sel]))
            )
        numbers["gain_sweep"] = {"band": [first.start, first.stop], "requested": gains, **realised}
        curves = {name: (np.asarray(gains), np.asarray(v)) for name, v in realised.items()}
        curves["requested"] = (np.asarray(gains), np.asarray(gains))
        plot_curves(
            ctx.out.path("gain_sweep.png"),
            curves,
            "requested gain on the band",
            "realised gain (mean ratio to D(π(λ))'s)",
        )
    return numbers
