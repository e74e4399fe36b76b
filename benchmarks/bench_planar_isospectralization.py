"""Planar isospectralization ("hearing the shape of a drum"): accuracy, flips and wall time.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_planar_isospectralization.py \
        [--cases halfway disk] [--steps 600] [--k 20] [--triangles 250] [--order 2] \
        [--out docs/figures/isospectralization]

Target: the star-shaped drum ``r(θ) = 1 + 0.15 cos 2θ + 0.08 cos 3θ + 0.05 sin 2θ − 0.06 sin 3θ``
(64 boundary vertices), its Dirichlet spectrum λ1..λk by P3 FEM on a fine mesh
(:func:`spec2shape.spectral.planar_spectrum`, converged to ~1e-6). Start shapes, of the
target's area and triangulated with about ``--triangles`` triangles (a few hundred
vertices): ``halfway`` (the harmonics at half amplitude) and ``disk``. Each case runs
:func:`spec2shape.baselines.isospectralize_planar` (defaults: P2, Adam 2e-3 → 2e-5) on one
thread and reports the mean relative eigenvalue error of the optimised discretisation, the
same error re-evaluated with P3 on the result mesh (the domain's spectrum, free of the P2
discretisation error), flipped triangles and the wall time; writes a PNG per case (start /
result / target, and the spectra; ``planar_<case>_<steps>.png``) and
``planar_benchmark_<steps>_p<order>.json`` under ``--out``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import scipy
import torch

from spec2shape.baselines import PlanarIsospectralizationConfig, isospectralize_planar
from spec2shape.sources.synthetic.contours import star_contour
from spec2shape.spectral import mesh_spectrum, planar_spectrum
from spec2shape.spectral.planar import polygon_area, triangulate_polygon

A = np.array([0.0, 0.15, 0.08])
B = np.array([0.0, 0.05, -0.06])
N_BOUNDARY = 64


def start_boundary(case: str, target: np.ndarray) -> np.ndarray:
    """The start polygon of ``case``, scaled to the target's area."""
    amp = {"halfway": 0.5, "disk": 0.0}[case]
    xy = star_contour(amp * A, amp * B, 1.0, N_BOUNDARY)
    return xy * np.sqrt(polygon_area(target) / polygon_area(xy))


def plot_case(path: Path, start, result, target_xy, faces, lam, mu, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(12, 3), dpi=80)
    for ax, (name, v) in zip(axes[:2], (("start", start), ("result", result)), strict=True):
        ax.triplot(v[:, 0], v[:, 1], faces, lw=0.3, color="0.4")
        ax.plot(*np.vstack([target_xy, target_xy[:1]]).T, "r-", lw=1, label="target boundary")
        ax.set_title(name)
        ax.set_aspect("equal")
        ax.axis("off")
    axes[2].fill(*target_xy.T, color="0.85", ec="r")
    axes[2].set_title("target")
    axes[2].set_aspect("equal")
    axes[2].axis("off")
    axes[0].legend(loc="lower left", fontsize=6, frameon=False)
    i = np.arange(1, mu.size + 1)
    axes[3].plot(i, lam / mu - 1, "b.-", label="result (P3)")
    axes[3].axhline(0, color="r", lw=0.8)
    axes[3].set_xlabel("i")
    axes[3].set_ylabel("λ_i / μ_i − 1")
    axes[3].legend(fontsize=7, frameon=False)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def run_case(case: str, args, target_xy: np.ndarray, mu: np.ndarray) -> dict:
    xy = start_boundary(case, target_xy)
    v, f = triangulate_polygon(xy, max_area=polygon_area(xy) / args.triangles)
    cfg = PlanarIsospectralizationConfig(k=args.k, steps=args.steps, order=args.order)
    start_p3 = mesh_spectrum(v, f, k=args.k, order=3, boundary="dirichlet")
    t = time.perf_counter()
    out = isospectralize_planar(v, f, mu, cfg)
    seconds = time.perf_counter() - t
    lam_p3 = mesh_spectrum(out.vertices, f, k=args.k, order=3, boundary="dirichlet")
    row = {
        "case": case,
        "order": args.order,
        "steps": args.steps,
        "vertices": int(v.shape[0]),
        "faces": int(f.shape[0]),
        "k": args.k,
        "steps_run": len(out.history),
        "start_rel_error_p3": float(np.mean(np.abs(start_p3 / mu - 1))),
        "rel_error_optimised": out.rel_error,
        "rel_error_p3": float(np.mean(np.abs(lam_p3 / mu - 1))),
        "max_rel_error_p3": float(np.max(np.abs(lam_p3 / mu - 1))),
        "flipped": out.flipped,
        "restarts": out.restarts,
        "seconds": seconds,
        "seconds_per_step": seconds / max(len(out.history), 1),
    }
    title = (
        f"{case}: {v.shape[0]} vertices, k={args.k} Dirichlet; mean rel. error "
        f"{row['start_rel_error_p3']:.1e} → {row['rel_error_p3']:.1e} (P3), "
        f"{out.flipped} flips, {seconds:.0f} s"
    )
    png = args.out / f"planar_{case}_{args.steps}.png"
    plot_case(png, v, out.vertices, target_xy, f, lam_p3, mu, title)
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", nargs="+", default=["halfway", "disk"])
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--k", type=int, default=20)
    parser.add_argument("--triangles", type=int, default=250)
    parser.add_argument("--order", type=int, default=2, help="FEM degree of the optimisation")
    parser.add_argument("--out", type=Path, default=Path("docs/figures/isospectralization"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    target_xy = star_contour(A, B, 1.0, N_BOUNDARY)
    mu = planar_spectrum(target_xy, k=args.k, order=3, boundary="dirichlet")
    rows = []
    for case in args.cases:
        rows.append(run_case(case, args, target_xy, mu))
        print(json.dumps(rows[-1]), flush=True)
    report = {
        "machine": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "torch": torch.__version__,
        "target": {"a": A.tolist(), "b": B.tolist(), "n_boundary": N_BOUNDARY},
        "target_evals": mu.tolist(),
        "rows": rows,
    }
    name = f"planar_benchmark_{args.steps}_p{args.order}.json"
    (args.out / name).write_text(json.dumps(report, indent=1))
    print("| case | vertices | steps | start error | error (optimised) | error (P3) | flips | s |")
    for r in rows:
        print(
            f"| {r['case']} | {r['vertices']} | {r['steps_run']} | {r['start_rel_error_p3']:.2e} "
            f"| {r['rel_error_optimised']:.2e} | {r['rel_error_p3']:.2e} | {r['flipped']} "
            f"| {r['seconds']:.0f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
