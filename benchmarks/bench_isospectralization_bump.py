"""Which branch does isospectralization land on? A sphere with a bump or a dent, ± the volume term.

    OMP_NUM_THREADS=1 python benchmarks/bench_isospectralization_bump.py \
        [--steps 500] [--evals 10 20] [--amplitude 0.25] [--start-amplitude 0] \
        [--volume-regs 10 0] [--out docs/figures/isospectralization]

Targets: the unit icosphere (subdivision 3, 642 vertices) displaced radially by
``r = 1 + A exp(−(1 − cos θ) / w)`` (θ from the +z pole, w = 0.08: a bump of half-width ~23°),
``A = +amplitude`` (outward bump) or ``−amplitude`` (inward dent), scaled to 0.1 m radius (the
size the published weights are tuned for). Start: the plain sphere, or with
``--start-amplitude a > 0`` the *opposite* feature at amplitude a (a small dent for the bump
target, a small bump for the dent) — does the result cross to the target's branch? Each
target is matched by :func:`spec2shape.baselines.isospectralize` (P1 lumped, the published
settings, ``--evals`` stages of ``--steps`` steps) for each ``--volume-regs`` weight (10: the
default). Reported per run: the result's radial height above its median radius where it
deviates most (the branch: > 0 outward, < 0 inward; the spectrum does not fix *where*), the
target's, the enclosed volume relative to the target's, the mean relative eigenvalue error
and the wall time; a PNG of the
radial profiles r(θ) and ``bump_benchmark[_start<a>].json`` under ``--out``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import torch
import trimesh

from spec2shape.baselines import IsospectralizationConfig, isospectralize
from spec2shape.baselines.isospectral_common import mean_relative_error
from spec2shape.spectral.autograd import fem_eigenvalues

WIDTH = 0.08
RADIUS_M = 0.1


def bumped(sphere: np.ndarray, amplitude: float) -> np.ndarray:
    cos_t = sphere[:, 2]
    r = 1.0 + amplitude * np.exp(-(1.0 - cos_t) / WIDTH)
    return sphere * r[:, None]


def feature_height(v: np.ndarray) -> float:
    """The signed radial extreme: ``r − median(r)`` at the vertex where ``|r − median(r)|`` is
    largest (about the centroid). Rotation invariant — the spectrum does not say *where* the
    bump is, and from the symmetric sphere it may grow anywhere; > 0: outward, < 0: inward."""
    r = np.linalg.norm(v - v.mean(0), axis=1)
    d = r - np.median(r)
    return float(d[np.argmax(np.abs(d))])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--evals", type=int, nargs="+", default=[10, 20])
    parser.add_argument("--amplitude", type=float, default=0.25)
    parser.add_argument("--start-amplitude", type=float, default=0.0)
    parser.add_argument("--volume-regs", type=float, nargs="+", default=[10.0, 0.0])
    parser.add_argument("--out", type=Path, default=Path("docs/figures/isospectralization"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    s = trimesh.creation.icosphere(3)
    sphere, f = np.asarray(s.vertices), np.asarray(s.faces)
    k = max(args.evals)
    rows, profiles = [], {}
    for name, amp in (("bump", args.amplitude), ("dent", -args.amplitude)):
        target = bumped(sphere, amp)
        start = bumped(sphere, -np.sign(amp) * args.start_amplitude)
        mu = fem_eigenvalues(torch.tensor(target), f, k, order=1, mass="lumped").numpy()
        vol_t = trimesh.Trimesh(target, f, process=False).volume
        profiles[f"target {name}"] = target
        for volume_reg in args.volume_regs:
            cfg = IsospectralizationConfig(
                evals=tuple(args.evals),
                steps=args.steps,
                volume_reg=volume_reg,
                length_unit_m=RADIUS_M,
            )
            t = time.perf_counter()
            out = isospectralize(start, f, mu, cfg)
            seconds = time.perf_counter() - t
            v = out.vertices
            row = {
                "target": name,
                "start_height": feature_height(start),
                "volume_reg": volume_reg,
                "target_height": feature_height(target),
                "result_height": feature_height(v),
                "volume_vs_target": float(trimesh.Trimesh(v, f, process=False).volume / vol_t),
                "start_rel_error": mean_relative_error(
                    fem_eigenvalues(torch.tensor(start), f, k, order=1, mass="lumped"), mu
                ),
                "rel_error": out.rel_error,
                "steps_run": len(out.history),
                "seconds": seconds,
            }
            row["branch"] = "outward" if row["result_height"] > 0 else "inward"
            rows.append(row)
            profiles[f"{name}, volume_reg={volume_reg:g}"] = v
            print(json.dumps(row), flush=True)
    tag = f"_start{args.start_amplitude:g}" if args.start_amplitude else ""
    _plot(args.out / f"bump_profiles{tag}.png", profiles, sphere)
    report = {
        "machine": platform.processor() or platform.machine(),
        "torch": torch.__version__,
        "mesh": {"vertices": int(len(sphere)), "faces": int(len(f))},
        "width": WIDTH,
        "amplitude": args.amplitude,
        "start_amplitude": args.start_amplitude,
        "rows": rows,
    }
    (args.out / f"bump_benchmark{tag}.json").write_text(json.dumps(report, indent=1))
    print("| target | volume_reg | start height | target height | result height | branch | "
          "volume / target | start error | error | s |")  # fmt: skip
    for r in rows:
        print(
            f"| {r['target']} | {r['volume_reg']:g} | {r['start_height']:+.3f} | "
            f"{r['target_height']:+.3f} | "
            f"{r['result_height']:+.3f} | {r['branch']} | {r['volume_vs_target']:.3f} | "
            f"{r['start_rel_error']:.2e} | {r['rel_error']:.2e} | {r['seconds']:.0f} |"
        )
    return 0


def _plot(path: Path, profiles: dict, sphere: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    theta = np.degrees(np.arccos(np.clip(sphere[:, 2], -1, 1)))
    order = np.argsort(theta)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3), dpi=80, sharey=True)
    for ax, name in zip(axes, ("bump", "dent"), strict=True):
        for label, v in profiles.items():
            if name not in label:
                continue
            r = np.linalg.norm(v, axis=1)
            style = "k-" if label.startswith("target") else None
            ax.plot(theta[order], r[order], style or ".", ms=2, label=label)
        ax.set_xlabel("polar angle θ (°)")
        ax.set_title(f"target: {name}")
        ax.legend(fontsize=7, frameon=False)
    axes[0].set_ylabel("radius (units of 0.1 m)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
