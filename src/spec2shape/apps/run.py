"""``apply(cfg)``: run one application over a trained checkpoint and write its files.

Behind ``python src/apply.py app=<name> ckpt_path=… app.<option>=…`` (``conf/apply.yaml``,
one ``conf/app/<name>.yaml`` per application). Each driver below reads its inputs
(:mod:`.inputs`), calls the application's plain function and writes, into the Hydra run
directory: PLY meshes / point clouds, a PNG panel (inputs, result and, where known, ground
truth and the NN baseline, coloured by per-vertex distance to the ground truth), the
eigenvalue plot (input spectrum, ρ of the result, the cubic-FEM spectrum recomputed on the
decoded mesh) and a JSON of the numbers. It returns the written paths.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf
from scipy.spatial import cKDTree

from spec2shape.evaluation.baselines import nearest_neighbor_spectrum
from spec2shape.geometry.remesh import decimate
from spec2shape.runs.checkpoints import TrainedRun, load_trained
from spec2shape.spectral import mesh_spectrum

from ..runs.inputs import RunData, Spectrum, load_shape, load_spectrum
from . import editing, exploration, matching, point_spectrum, style_eval, style_transfer
from .outputs import Outputs
from .render import Panel, plot_curves, plot_spectra, render_panels
from .shape_from_spectrum import (
    decode_spectrum,
    encode_shape,
    recomputed_spectrum,
    spectral_error,
    super_resolve,
)

log = logging.getLogger(__name__)

__all__ = ["APPS", "apply"]


@dataclass
class Context:
    """What every driver needs: the run, its data, the output writer."""

    run: TrainedRun
    data: RunData
    out: Outputs

    @property
    def model(self):
        return self.run.model

    @property
    def k(self) -> int:
        return self.run.k

    @property
    def faces(self) -> np.ndarray | None:
        """Connectivity of the decoder's output (None for point-cloud models)."""
        return self.data.faces if self.run.mode == "mesh" else None

    def spectrum(self, spec, decimate_to: int | None = None, name: str = "input") -> Spectrum:
        """A spectrum input; with ``decimate_to`` the input mesh is decimated first."""
        s = load_spectrum(spec, self.k, self.data)
        if decimate_to:
            if s.vertices is None:
                raise ValueError(f"{name}={spec!r}: decimate needs a mesh input, not eigenvalues.")
            v, f = decimate(s.vertices, s.faces, int(decimate_to), source=str(spec))
            evals = mesh_spectrum(
                v,
                f,
                k=self.k,
                order=self.data.order,
                normalize=self.data.normalize,
                component="largest",
            )
            s = Spectrum(evals, f"{s.name} decimated to {len(v)} vertices", v, f, s.row)
        return s

    def fem(self, vertices) -> np.ndarray | None:
        if self.faces is None:
            return None
        return recomputed_spectrum(
            vertices, self.faces, self.k, self.data.order, self.data.normalize
        )


def _distance(pred, truth, mode: str) -> np.ndarray:
    """Per-vertex distance to the ground truth (meshes in correspondence) or to its points."""
    pred, truth = np.asarray(pred), np.asarray(truth)
    if mode == "mesh" and pred.shape == truth.shape:
        return np.linalg.norm(pred - truth, axis=1)
    return cKDTree(truth).query(pred)[0]


def _mse(pred, truth, mode: str) -> float:
    return float(np.mean(_distance(pred, truth, mode) ** 2))


def _input_panel(title: str, s: Spectrum) -> Panel | None:
    return None if s.vertices is None else Panel(title, s.vertices, s.faces)


def _err(d: dict, key: str, value) -> None:
    if value is not None:
        d[key] = value


# --------------------------------------------------------------------- applications
def run_shape_from_spectrum(ctx: Context, cfg: DictConfig) -> dict:
    """Application 1: D(π(λ)) of a mesh / eigenvalues / test shape (super-resolution)."""
    s = ctx.spectrum(cfg.input, cfg.get("decimate"))
    res = super_resolve(ctx.model, s.evals, ctx.faces, ctx.data.order, ctx.data.normalize)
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
    panels = [p for p in [_input_panel(f"input ({s.name})", s)] if p]
    if truth is not None:
        numbers["shape_error"] = _mse(res["vertices"], truth, mode)
        numbers["shape_error_nn"] = _mse(nn_shape, truth, "mesh")
        panels += [
            Panel(
                f"D(π(λ)) err {numbers['shape_error']:.3g}",
                res["vertices"],
                ctx.faces,
                _distance(res["vertices"], truth, mode),
            ),
            Panel(
                f"NN baseline err {numbers['shape_error_nn']:.3g}",
                nn_shape,
                ctx.data.faces,
                _distance(nn_shape, truth, "mesh"),
            ),
            Panel("ground truth", truth, ctx.data.faces),
        ]
    else:
        panels += [
            Panel("D(π(λ))", res["vertices"], ctx.faces),
            Panel("NN baseline", nn_shape, ctx.data.faces),
        ]
    render_panels(ctx.out.path("panel.png"), panels)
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
        _err(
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
            numbers["shape_error"] = _mse(res.vertices, truth, ctx.run.mode)
            numbers["shape_error_pose_input"] = _mse(pose, truth, ctx.run.mode)
        panels = [p for p in [_input_panel(f"style ({style.name})", style)] if p]
        panels.append(Panel(f"pose ({pose_name})", pose, pose_faces))
        panels.append(
            Panel(
                "result D(v*)",
                res.vertices,
                ctx.faces,
                None if truth is None else _distance(res.vertices, truth, "mesh"),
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


def run_exploration(ctx: Context, cfg: DictConfig) -> dict:
    """Application 3: bilinear grids (latent, eigenvalues) of four inputs, a two-shape path."""
    if len(cfg.inputs) != 4:
        raise ValueError(
            f"app.inputs needs 4 shapes/spectra (the grid corners), got {len(cfg.inputs)}."
        )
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
        )
    path = exploration.explore_path(ctx.model, lam[0], lam[1], int(cfg.path_steps), "latent")
    for t, shape in enumerate(path):
        ctx.out.mesh(f"path/step{t}", shape, ctx.faces)
    render_panels(
        ctx.out.path("path.png"),
        [Panel(f"t={t / (len(path) - 1):.2f}", x, ctx.faces) for t, x in enumerate(path)],
        title="linear path in latent space",
        panel_size=1.8,
    )
    inputs = [p for s in spectra if (p := _input_panel(s.name, s))]
    if inputs:
        render_panels(ctx.out.path("inputs.png"), inputs, title="grid corners (inputs)")
    plot_spectra(ctx.out.path("spectra.png"), {s.name: s.evals for s in spectra})
    return numbers


def _bands(cfg: DictConfig, k: int) -> list:
    if cfg.get("preset"):
        preset = {"low_pass": editing.low_pass, "band_pass": editing.band_pass}.get(cfg.preset)
        if preset is None:
            raise ValueError(f"app.preset must be low_pass or band_pass, got {cfg.preset!r}.")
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
    _err(numbers, "error_fem_vs_mu", None if fem is None else spectral_error(fem, edit["mu"]))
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


def run_point_spectrum(ctx: Context, cfg: DictConfig) -> dict:
    """Application 5: ρ(E(X)) of a point cloud beside Belkin and local triangulation."""
    if ctx.run.mode != "points":
        raise ValueError(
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
        ctx.model, pts, tuple(cfg.methods), reference, ctx.data.normalize
    )
    ctx.out.mesh("points", pts)
    for method, ev in res["spectra"].items():
        if ev is not None:
            ctx.out.array(f"spectrum_{method}", ev)
    curves = {"reference (cubic FEM of the mesh)": reference, **res["spectra"]}
    plot_spectra(ctx.out.path("spectra.png"), curves, title=f"spectrum of {name}")
    render_panels(ctx.out.path("panel.png"), [Panel(name, pts)])
    return {"input": name, "n_points": len(pts), **res}


def run_matching(ctx: Context, cfg: DictConfig) -> dict:
    """Application 6: correspondence from spectra, label transfer, ICT evaluation vs ICP."""
    numbers: dict = {}
    if cfg.get("a") is not None and cfg.get("b") is not None:
        shapes = []
        for spec in (cfg.a, cfg.b):
            s = ctx.spectrum(spec, None, "app.a/b") if ctx.run.mode == "mesh" else None
            if s is not None and s.vertices is None:
                raise ValueError(f"matching needs shapes, {spec!r} holds eigenvalues only.")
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
                raise ValueError(
                    f"{cfg.labels}: {labels.shape[0]} labels for {len(a.vertices)} "
                    "vertices of app.a; give one label per vertex of A."
                )
            ctx.out.array("labels_b", labels[res["p2p"]])
        render_panels(ctx.out.path("transfer.png"), panels, title="coordinate texture A → B")
        numbers.update({"a": a.name, "b": b.name, "n_a": len(a.vertices), "n_b": len(b.vertices)})
    if cfg.get("evaluate_ict") or cfg.get("evaluate_dataset"):
        numbers.update(_evaluate_matching(ctx, cfg))
    if not numbers:
        raise ValueError(
            "app=matching needs app.a and app.b, app.evaluate_ict=<FaceXModel dir> or "
            "app.evaluate_dataset=true."
        )
    return numbers


def _evaluate_matching(ctx: Context, cfg: DictConfig) -> dict:
    """Geodesic-error curves, ours vs ICP, on remeshed pairs (ICT identities or test shapes)."""
    from . import matching_eval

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
        ctx.data.order,
        ctx.data.normalize,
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
        raise ValueError(
            f"all {len(pairs)} remeshed evaluation pairs were refused by the FEM (degenerate "
            "faces left by the remeshing); see the warnings above."
        )
    p = kept[0]
    lam = [
        mesh_spectrum(v, f, k=ctx.k, order=ctx.data.order, normalize=ctx.data.normalize)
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


APPS = {
    "shape_from_spectrum": run_shape_from_spectrum,
    "style_transfer": run_style_transfer,
    "exploration": run_exploration,
    "editing": run_editing,
    "point_spectrum": run_point_spectrum,
    "matching": run_matching,
}


def apply(cfg: DictConfig, output_dir: str | Path) -> list[Path]:
    """Run ``cfg.app.name`` over ``cfg.ckpt_path``; returns the written files (JSON last)."""
    if not str(cfg.get("ckpt_path") or ""):
        raise ValueError("ckpt_path is required: pass ckpt_path=<run dir>/checkpoints/<name>.ckpt")
    name = cfg.app.name
    if name not in APPS:
        raise ValueError(f"unknown app {name!r}; choose one of {sorted(APPS)}.")
    run = load_trained(cfg.ckpt_path)
    data = RunData.open(cfg.data_path, run.k) if cfg.get("data_path") else RunData.of_run(run)
    ctx = Context(run, data, Outputs(output_dir))
    numbers = APPS[name](ctx, cfg.app)
    numbers = {
        "app": name,
        "ckpt_path": str(run.ckpt_path),
        "dataset": str(data.path),
        "config": OmegaConf.to_container(cfg.app, resolve=True),
        **numbers,
    }
    ctx.out.json("numbers", numbers)
    return ctx.out.paths
