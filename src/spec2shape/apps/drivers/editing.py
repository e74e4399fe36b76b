"""Driver of ``app=editing``: scale eigenvalue bands, decode D(π(μ)) and compare ρ(E(D(π(μ))))
and the recomputed FEM spectrum with the requested μ; say per band whether the FEM spectrum
of the result honours the edit (:func:`~spec2shape.apps.editing.check_edit`, against the
unedited decode D(π(λ))), and, with ``app.evaluate_shapes=N``, the same over N test shapes.
With ``app.refine=true`` the edit is also refined with the exact spectrum in the loop
(:func:`~spec2shape.apps.editing.refine_edit`): the refined mesh is saved and checked the same
way, and the evaluation reports D(π(μ)), the latent refinement alone and latent + vertex
correction side by side (the ablation).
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
    if fem is not None and base_fem is not None:
        numbers["rest_drift"] = editing.rest_drift(fem, base_fem, bands)
    if _refine_requested(cfg, ctx) and bands:
        ref = _refine(ctx, cfg, s.evals, bands)
        ctx.out.mesh("refined", ref["vertices"], ctx.faces)
        ref_fem = ctx.fem(ref["vertices"])
        checks = editing.check_edit(ref_fem, base_fem, bands)
        numbers["refined"] = {
            "target": cfg.refine_target,
            "vertex_correction": bool(cfg.refine_vertices),
            "bands_realised": [_check_json(c) for c in checks],
            "honoured": all(c.verdict == "honoured" for c in checks),
            "rest_drift": editing.rest_drift(ref_fem, base_fem, bands),
            "misfit": {"start": ref["misfits_latent"][0], "end": _final_misfit(ref)},
            "steps": ref["steps"],
            "seconds": ref["seconds"],
        }
        for c in checks:
            (log.info if c.verdict == "honoured" else log.warning)(
                "refined edit %s (%d steps, %.1f s)", c.describe(), ref["steps"], ref["seconds"]
            )
    n_shapes = int(cfg.get("evaluate_shapes") or 0)
    if n_shapes and bands:
        numbers["evaluation"] = _evaluate(ctx, bands, n_shapes, cfg)
    return numbers


def _refine_requested(cfg: DictConfig, ctx: Context) -> bool:
    if not cfg.get("refine"):
        return False
    if ctx.faces is None:
        raise ConfigError(
            "app.refine=true needs a mesh checkpoint (the FEM spectrum of the decoded mesh is "
            "in the loop); point-cloud models cannot be refined this way."
        )
    return True


def _refine(ctx: Context, cfg: DictConfig, evals, bands, vertex: bool | None = None) -> dict:
    return editing.refine_edit(
        ctx.model, evals, bands, ctx.faces, order=cfg.order, target=cfg.refine_target,
        vertex=bool(cfg.refine_vertices) if vertex is None else vertex,
        latent_steps=int(cfg.refine_latent_steps), vertex_steps=int(cfg.refine_vertex_steps),
        vertex_lr=float(cfg.refine_vertex_lr), smoothness=float(cfg.refine_smoothness),
        diffusion=float(cfg.refine_diffusion), flip_barrier=float(cfg.refine_flip_barrier),
        fem_order=int(cfg.refine_order),
    )  # fmt: skip


def _final_misfit(ref: dict) -> float:
    return min(ref["misfits_vertex"] or ref["misfits_latent"])


def _check_json(c: editing.BandCheck) -> dict:
    b = c.band
    return {
        "band": [b.start, b.stop],
        "requested": b.gain,
        "realised": c.realised,
        "share_of_requested_change": c.share,
        "verdict": c.verdict,
    }


def _evaluate(ctx: Context, bands, n_shapes: int, cfg: DictConfig) -> dict:
    """The edit on the first ``n_shapes`` test shapes: per band the FEM-realised gain, its
    share of the request and the verdicts; Σ|Δλ|/λ to μ of the edited vs unedited decode;
    the rest-of-spectrum drift. With ``app.refine``, the same for the latent refinement alone
    and for latent + vertex correction, with their steps and seconds (the ablation)."""
    if ctx.faces is None:
        raise ConfigError("app.evaluate_shapes needs a mesh checkpoint (FEM of the decoded mesh).")
    methods = ["D(π(μ))"]
    if _refine_requested(cfg, ctx):
        methods += ["latent refinement", "latent + vertex correction"]
    rows = ctx.data.rows("test")[:n_shapes]
    per_band: dict = {m: {} for m in methods}
    dist: dict = {m: [] for m in methods}
    drift: dict = {m: [] for m in methods}
    cost: dict = {m: [] for m in methods}
    dist_base = []
    for r in rows:
        lam = ctx.data.evals[r]
        base = editing.decode_edit(ctx.model, lam, [])
        edit = editing.decode_edit(ctx.model, lam, bands, order=cfg.order)
        base_fem = ctx.fem(base["vertices"])
        results = {"D(π(μ))": edit["vertices"]}
        if len(methods) > 1:
            ref = _refine(ctx, cfg, lam, bands, vertex=True)
            results["latent refinement"] = ref["latent"]
            results["latent + vertex correction"] = ref["vertices"]
            n_latent = len(ref["misfits_latent"]) - 1
            cost["latent refinement"].append((n_latent, ref["seconds_latent"]))
            cost["latent + vertex correction"].append((ref["steps"], ref["seconds"]))
        dist_base.append(spectral_error(base_fem, edit["mu"]))
        for method, vertices in results.items():
            fem = ctx.fem(vertices)
            dist[method].append(spectral_error(fem, edit["mu"]))
            drift[method].append(editing.rest_drift(fem, base_fem, bands))
            for c in editing.check_edit(fem, base_fem, bands):
                key = f"{c.band.start}..{c.band.stop} x {c.band.gain:g}"
                per_band[method].setdefault(key, []).append(c)
    db = np.asarray(dist_base)
    out = {"n_shapes": len(rows), "bands": {}, "methods": {}}
    for method in methods:
        bands_out = {}
        for key, checks in per_band[method].items():
            share = np.array([c.share for c in checks])
            realised = np.array([c.realised for c in checks])
            verdicts = [c.verdict for c in checks]
            bands_out[key] = {
                "realised_gain": _stats(realised),
                "share_of_requested_change": _stats(share),
                "verdicts": {v: verdicts.count(v) for v in sorted(set(verdicts))},
            }
            log.info("%s, edit %s over %d test shapes: %s", method, key, len(checks),
                     bands_out[key])  # fmt: skip
        de = np.asarray(dist[method])
        entry = {
            "bands": bands_out,
            "fem_distance_to_mu": {"edited": _stats(de), "edited_closer": int((de < db).sum())},
            "rest_drift": _stats(np.asarray(drift[method])),
        }
        if cost[method]:
            entry["steps"] = cost[method][0][0]
            entry["seconds"] = _stats(np.asarray([c[1] for c in cost[method]]))
        out["methods"][method] = entry
    # D(π(μ))'s numbers also at the top level (the layout before refinement existed).
    out["bands"] = out["methods"]["D(π(μ))"]["bands"]
    out["fem_distance_to_mu"] = {
        "edited": out["methods"]["D(π(μ))"]["fem_distance_to_mu"]["edited"],
        "unedited_baseline": _stats(db),
        "edited_closer": out["methods"]["D(π(μ))"]["fem_distance_to_mu"]["edited_closer"],
    }
    return out


def _stats(values: np.ndarray) -> dict:
    return {"mean": float(values.mean()), "std": float(values.std())}
