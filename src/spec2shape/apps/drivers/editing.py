"""Driver of ``app=editing``: scale eigenvalue bands, decode D(π(μ)) and compare ρ(E(D(π(μ))))
and the recomputed FEM spectrum with the requested μ; say per band whether the FEM spectrum
of the result honours the edit (:func:`~spec2shape.apps.editing.check_edit`, against the
unedited decode D(π(λ))), and, with ``app.evaluate_shapes=N``, the same over N test shapes.
"""

from __future__ import annotations

import logging

import numpy as np
from omegaconf import DictConfig

from spec2shape.apps import editing
from spec2shape.apps.drivers.common import Context, set_if
from spec2shape.apps.shape_from_spectrum import spectral_error
from spec2shape.errors import ConfigError, InputError
from spec2shape.evaluation.render import Panel, plot_curves, plot_spectra, render_panels

log = logging.getLogger(__name__)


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
    base_fem = ctx.fem(base["vertices"])
    title = None
    if fem is not None and base_fem is not None:
        set_if(numbers, "error_fem_unedited_vs_mu", spectral_error(base_fem, edit["mu"]))
        checks = editing.check_edit(fem, base_fem, bands)
        numbers["bands_realised"] = [_check_json(c) for c in checks]
        numbers["honoured"] = all(c.verdict == "honoured" for c in checks)
        for c in checks:
            (log.info if c.verdict == "honoured" else log.warning)("edit %s", c.describe())
        title = "; ".join(c.describe() for c in checks)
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
        title=title,
        panel_size=3.6,
        up=ctx.up,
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
    n_shapes = int(cfg.get("evaluate_shapes") or 0)
    if n_shapes and bands:
        numbers["evaluation"] = _evaluate(ctx, bands, n_shapes, cfg.order)
    return numbers


def _check_json(c: editing.BandCheck) -> dict:
    b = c.band
    return {
        "band": [b.start, b.stop],
        "requested": b.gain,
        "realised": c.realised,
        "share_of_requested_change": c.share,
        "verdict": c.verdict,
    }


def _evaluate(ctx: Context, bands, n_shapes: int, order: str) -> dict:
    """The edit on the first ``n_shapes`` test shapes: per band the FEM-realised gain, its
    share of the request and the verdicts; Σ|Δλ|/λ to μ of the edited vs unedited decode."""
    if ctx.faces is None:
        raise ConfigError("app.evaluate_shapes needs a mesh checkpoint (FEM of the decoded mesh).")
    rows = ctx.data.rows("test")[:n_shapes]
    per_band: dict = {}
    dist_edit, dist_base = [], []
    for r in rows:
        lam = ctx.data.evals[r]
        base = editing.decode_edit(ctx.model, lam, [])
        edit = editing.decode_edit(ctx.model, lam, bands, order=order)
        fem, base_fem = ctx.fem(edit["vertices"]), ctx.fem(base["vertices"])
        if fem is None or base_fem is None:
            continue
        dist_edit.append(spectral_error(fem, edit["mu"]))
        dist_base.append(spectral_error(base_fem, edit["mu"]))
        for c in editing.check_edit(fem, base_fem, bands):
            key = f"{c.band.start}..{c.band.stop} x {c.band.gain:g}"
            per_band.setdefault(key, []).append(c)
    out = {"n_shapes": len(dist_edit), "bands": {}}
    for key, checks in per_band.items():
        share = np.array([c.share for c in checks])
        realised = np.array([c.realised for c in checks])
        verdicts = [c.verdict for c in checks]
        out["bands"][key] = {
            "realised_gain": {"mean": float(realised.mean()), "std": float(realised.std())},
            "share_of_requested_change": {"mean": float(share.mean()), "std": float(share.std())},
            "verdicts": {v: verdicts.count(v) for v in sorted(set(verdicts))},
        }
        log.info("edit %s over %d test shapes: %s", key, len(checks), out["bands"][key])
    de, db = np.asarray(dist_edit), np.asarray(dist_base)
    out["fem_distance_to_mu"] = {
        "edited": {"mean": float(de.mean()), "std": float(de.std())},
        "unedited_baseline": {"mean": float(db.mean()), "std": float(db.std())},
        "edited_closer": int((de < db).sum()),
    }
    return out
