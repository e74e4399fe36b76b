"""Driver of ``app=matching``: correspondence from spectra through the decoded template, label
transfer, and the remeshed-pairs evaluation against ICP.
"""

from __future__ import annotations

import numpy as np
from omegaconf import DictConfig

from spec2shape.apps import matching
from spec2shape.apps.drivers.common import Context
from spec2shape.apps.shape_from_spectrum import encode_shape
from spec2shape.errors import InputError
from spec2shape.evaluation.render import Panel, plot_curves, render_panels
from spec2shape.runs.inputs import Spectrum, load_shape


def run_matching(ctx: Context, cfg: DictConfig) -> dict:
    """Application 6: correspondence from spectra, label transfer, ICT evaluation vs ICP."""
    numbers: dict = {}
    if cfg.get("a") is not None and cfg.get("b") is not None:
        shapes = []
        for spec in (cfg.a, cfg.b):
            s = ctx.spectrum(spec, None, "app.a/b") if ctx.run.mode == "mesh" else None
            if s is not None and s.vertices is None:
                raise InputError(f"matching needs shapes, {spec!r} holds eigenvalues only.")
            if s is None:  # point clouds: spectrum from the PointNet
                pts, _, nm = load_shape(spec, "points", None, ctx.data)
                s = Spectrum(encode_shape(ctx.model, pts)[1], nm, pts, None)
            shapes.append(s)
        a, b = shapes
        opts = {"k0": int(cfg.k0), "k1": int(cfg.k1)}
        # Texture transfer A → B needs the map B → A.
        res = matching.match_from_spectrum(
            ctx.model, b.vertices, b.evals, a.vertices, a.evals, b.faces, a.faces, **opts
        )
        icp, _ = matching.icp_match(b.vertices, a.vertices, int(cfg.icp_iterations))
        colors = (a.vertices - a.vertices.min(0)) / np.ptp(a.vertices, axis=0).clip(1e-12)
        ctx.out.mesh("a", a.vertices, a.faces)
        ctx.out.mesh("b", b.vertices, b.faces)
        ctx.out.mesh("decoded_a", res["decoded_b"], ctx.faces)
        ctx.out.mesh("decoded_b", res["decoded_a"], ctx.faces)
        ctx.out.array("map_b_to_a", res["p2p"])
        ctx.out.array("map_b_to_a_icp", icp)
        panels = [
            Panel(f"A ({a.name})", a.vertices, a.faces, colors=colors),
            Panel("B, ours", b.vertices, b.faces, colors=colors[res["p2p"]]),
            Panel("B, ICP + NN", b.vertices, b.faces, colors=colors[icp]),
        ]
        if cfg.get("labels"):
            labels = np.load(cfg.labels)
            if labels.shape[0] != len(a.vertices):
                raise InputError(
                    f"{cfg.labels}: {labels.shape[0]} labels for {len(a.vertices)} "
                    "vertices of app.a; give one label per vertex of A."
                )
            ctx.out.array("labels_b", labels[res["p2p"]])
        render_panels(ctx.out.path("transfer.png"), panels, title="coordinate texture A → B")
        numbers.update({"a": a.name, "b": b.name, "n_a": len(a.vertices), "n_b": len(b.vertices)})
    if cfg.get("evaluate_ict") or cfg.get("evaluate_dataset"):
        numbers.update(_evaluate_matching(ctx, cfg))
    if not numbers:
        raise InputError(
            "app=matching needs app.a and app.b, app.evaluate_ict=<FaceXModel dir> or "
            "app.evaluate_dataset=true."
        )
    return numbers


def _evaluate_matching(ctx: Context, cfg: DictConfig) -> dict:
    """Geodesic-error curves, ours vs ICP, on remeshed pairs (ICT identities or test shapes)."""
    from spec2shape.apps import matching_eval

    if cfg.get("evaluate_ict"):
        pairs = matching_eval.ict_matching_set(
            cfg.evaluate_ict, ctx.data, int(cfg.n_pairs), float(cfg.identity_scale), int(cfg.seed)
        )
        label = f"ICT, identities ~ N(0, {float(cfg.identity_scale):g}²)"
    else:
        pairs = matching_eval.dataset_matching_set(ctx.data, int(cfg.n_pairs), int(cfg.seed))
        label = "test shapes of the run's dataset"
    opts = {"k0": int(cfg.k0), "k1": int(cfg.k1)}
    ev = matching_eval.evaluate_matching(
        ctx.model,
        pairs,
        ctx.data.faces,
        ctx.data.settings,
        int(cfg.icp_iterations),
        **opts,
    )
    plot_curves(
        ctx.out.path("geodesic_error_curve.png"),
        {name: (ev["thresholds"], 100 * c) for name, c in ev["curves"].items()},
        "geodesic error / √area",
        "% of correspondences",
        title=f"{len(pairs)} remeshed pairs, {label} (Kim et al. 2011)",
    )
    kept = [q for i, q in enumerate(pairs) if i not in ev["skipped_pairs"]]
    if not kept:
        raise InputError(
            f"all {len(pairs)} remeshed evaluation pairs were refused by the FEM (degenerate "
            "faces left by the remeshing); see the warnings above."
        )
    p = kept[0]
    lam = [
        ctx.run.spectrum(v, f, source="matching pair")
        for v, f in ((p.vertices_b, p.faces_b), (p.vertices_a, p.faces_a))
    ]
    res = matching.match_from_spectrum(
        ctx.model, p.vertices_b, lam[0], p.vertices_a, lam[1], p.faces_b, p.faces_a, **opts
    )
    icp, _ = matching.icp_match(p.vertices_b, p.vertices_a, int(cfg.icp_iterations))
    colors = (p.vertices_a - p.vertices_a.min(0)) / np.ptp(p.vertices_a, axis=0)
    render_panels(
        ctx.out.path("evaluation_transfer.png"),
        [
            Panel("A (remeshed)", p.vertices_a, p.faces_a, colors=colors),
            Panel("B, ours", p.vertices_b, p.faces_b, colors=colors[res["p2p"]]),
            Panel("B, ICP + NN", p.vertices_b, p.faces_b, colors=colors[icp]),
        ],
        title="texture transfer through the map, evaluation pair 0",
    )
    return {
        "evaluation": {
            "set": label,
            "n_pairs": len(pairs) - len(ev["skipped_pairs"]),
            "skipped_pairs": ev["skipped_pairs"],
            "percent_under": ev["percent_under"],
            "mean_error": ev["mean_error"],
            "curves": ev["curves"],
            "thresholds": ev["thresholds"],
        }
    }
