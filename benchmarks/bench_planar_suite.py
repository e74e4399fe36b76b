"""Planar isospectralization on a suite of targets it was not tuned on (issue 30).

    OMP_NUM_THREADS=1 python benchmarks/bench_planar_suite.py [--targets ...] [--starts ...] \
        [--boundaries neumann dirichlet] [--out docs/results/planar_suite/rows.jsonl] [--report]

The suite: :data:`TARGETS`, 14 planar domains chosen to cover what a user would try, not
around the method — convex and non-convex, smooth and polygonal, elongated, with lobes and
narrow necks, an L-shape, and the Gordon–Webb–Wolpert isospectral pair (two different drums
with the same Dirichlet and Neumann spectra: a pair is judged by its spectrum, never by the
shape it lands on). Every target is scaled to unit area and centred; smooth boundaries are
sampled at 96 vertices. Starts (:data:`STARTS`), of the target's area: a disk, an ellipse of
aspect 1.5 and an oval of aspect 2.5 turned by 90°, triangulated with ``--triangles``
triangles (300–600 vertices).

Per (target, start, boundary) pair the runner computes the target's first ``--k`` = 20
eigenvalues by P3 FEM on a fine mesh (:func:`spec2shape.spectral.planar_spectrum`), runs
:func:`spec2shape.baselines.isospectralize_planar` with ``PlanarIsospectralizationConfig(k,
boundary)`` — the defaults, no per-target tuning — and records the mean relative eigenvalue
error at the start and at the end (in the optimiser's discretisation and re-checked with P3
on the result mesh), the flipped triangles, the steps and the seconds. One JSON line per
pair is appended to ``--out`` as soon as it is done, so an interrupted run resumes where it
stopped. ``--set name=value ...`` runs an ablation (config overrides, recorded in the row's
``config``). ``--report`` prints the table and the fraction of the default's pairs that meet
the target of issue 30: P3 mean relative error ≤ 2e-3, no flipped triangle, ≤ 300 s.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

TARGET_ERROR, TARGET_SECONDS = 2e-3, 300.0
N_SMOOTH = 96


def _unit(xy) -> np.ndarray:
    """Counter-clockwise, centred on its centroid, scaled to unit area."""
    from spec2shape.spectral.planar import polygon_area

    xy = np.asarray(xy, dtype=np.float64)
    x, y = xy[:, 0], xy[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    signed = cross.sum() / 2
    centroid = np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6 * signed)
    xy = xy - centroid
    if signed < 0:
        xy = xy[::-1]
    return xy / np.sqrt(polygon_area(xy))


def _polar(r, n: int = N_SMOOTH) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rho = r(t)
    return np.stack([rho * np.cos(t), rho * np.sin(t)], axis=1)


def _ellipse(aspect: float, n: int = N_SMOOTH, turn: float = 0.0) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    xy = np.stack([aspect * np.cos(t), np.sin(t)], axis=1)
    c, s = np.cos(turn), np.sin(turn)
    return xy @ np.array([[c, s], [-s, c]])


def _cassini(a_over_c: float, n: int = N_SMOOTH) -> np.ndarray:
    """A Cassini oval with ``a / c`` just above 1: two round lobes on a narrow neck."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    c2, a4 = 1.0, a_over_c**4
    r2 = c2 * np.cos(2 * t) + np.sqrt(c2**2 * np.cos(2 * t) ** 2 + a4 - c2**2)
    r = np.sqrt(r2)
    return np.stack([r * np.cos(t), r * np.sin(t)], axis=1)


# name -> (kind, boundary polygon of unit area)
TARGETS = {
    "ellipse_2": ("convex, smooth", _unit(_ellipse(2.0))),
    "ellipse_4": ("convex, smooth, elongated", _unit(_ellipse(4.0))),
    "square": ("convex, polygonal", _unit([(0, 0), (1, 0), (1, 1), (0, 1)])),
    "triangle": ("convex, polygonal", _unit([(0, 0), (1, 0), (0.5, np.sqrt(3) / 2)])),
    "rectangle_3": ("convex, polygonal, elongated", _unit([(0, 0), (3, 0), (3, 1), (0, 1)])),
    "l_shape": (
        "non-convex, polygonal",
        _unit([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]),
    ),
    "cross": (
        "non-convex, polygonal, four arms",
        _unit(
            [
                (1, 0),
                (2, 0),
                (2, 1),
                (3, 1),
                (3, 2),
                (2, 2),
                (2, 3),
                (1, 3),
                (1, 2),
                (0, 2),
                (0, 1),
                (1, 1),
            ]
        ),
    ),  # fmt: skip
    "notched_rectangle": (
        "non-convex, polygonal",
        _unit([(0, 0), (2, 0), (2, 1), (1.2, 1), (1.0, 0.5), (0.8, 1), (0, 1)]),
    ),
    "peanut": ("non-convex, smooth, two lobes on a narrow neck", _unit(_cassini(1.08))),
    "trefoil": (
        "non-convex, smooth, three lobes",
        _unit(_polar(lambda t: 1 + 0.45 * np.cos(3 * t))),
    ),
    "star_5": ("non-convex, smooth, five arms", _unit(_polar(lambda t: 1 + 0.35 * np.cos(5 * t)))),
    "kidney": (
        "non-convex, smooth, one dent",
        _unit(_polar(lambda t: 1 + 0.25 * np.cos(t) - 0.3 * np.cos(2 * t))),
    ),
    # Gordon, Webb & Wolpert (1992): isospectral, not congruent (7 half-squares each).
    "gww_a": (
        "isospectral pair (GWW), polygonal",
        _unit([(2, 0), (3, 1), (3, 2), (1, 2), (1, 3), (0, 2), (1, 1), (2, 1)]),
    ),
    "gww_b": (
        "isospectral pair (GWW), polygonal",
        _unit([(2, 0), (2, 1), (3, 1), (2, 2), (1, 2), (1, 3), (0, 3), (0, 2)]),
    ),
}
STARTS = {
    "disk": lambda: _unit(_ellipse(1.0)),
    "ellipse_1.5": lambda: _unit(_ellipse(1.5)),
    "oval_2.5_turned": lambda: _unit(_ellipse(2.5, turn=np.pi / 2)),
}


def target_spectrum(name: str, k: int, boundary: str) -> np.ndarray:
    """P3 eigenvalues of a target on a fine mesh (≈ 4,000 triangles)."""
    from spec2shape.spectral import planar_spectrum

    return planar_spectrum(TARGETS[name][1], k=k, order=3, boundary=boundary,
                           max_area=1.0 / 4000)  # fmt: skip


def run_pair(
    target: str, start: str, boundary: str, k: int, triangles: int, overrides: dict | None = None
) -> dict:
    from spec2shape.baselines import PlanarIsospectralizationConfig, isospectralize_planar
    from spec2shape.spectral import mesh_spectrum
    from spec2shape.spectral.planar import triangulate_polygon

    mu = target_spectrum(target, k, boundary)
    v, f = triangulate_polygon(STARTS[start](), max_area=1.0 / triangles)
    overrides = dict(overrides or {})
    cfg = PlanarIsospectralizationConfig(k=k, boundary=boundary, **overrides)
    start_p3 = mesh_spectrum(v, f, k=k, order=3, boundary=boundary)
    t = time.perf_counter()
    out = isospectralize_planar(v, f, mu, cfg)
    seconds = time.perf_counter() - t
    lam_p3 = mesh_spectrum(out.vertices, f, k=k, order=3, boundary=boundary)
    error = float(np.mean(np.abs(lam_p3 / mu - 1)))
    return {
        "target": target,
        "kind": TARGETS[target][0],
        "start": start,
        "boundary": boundary,
        "k": k,
        "vertices": int(v.shape[0]),
        "faces": int(f.shape[0]),
        "config": overrides or "PlanarIsospectralizationConfig defaults",
        "start_rel_error_p3": float(np.mean(np.abs(start_p3 / mu - 1))),
        "rel_error_optimised": float(out.rel_error),
        "rel_error_p3": error,
        "final_ratio_p3": (lam_p3 / mu - 1).tolist(),
        "flipped": int(out.flipped),
        "restarts": int(out.restarts),
        "steps": len(out.history),
        "seconds": seconds,
        "meets_target": bool(
            error <= TARGET_ERROR and out.flipped == 0 and seconds <= TARGET_SECONDS
        ),  # fmt: skip
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def _key(row: dict) -> tuple[str, str, str, str]:
    config = row["config"]
    return (row["target"], row["start"], row["boundary"],
            json.dumps(config, sort_keys=True) if isinstance(config, dict) else "")  # fmt: skip


def done_pairs(path: Path) -> set[tuple[str, str, str, str]]:
    if not path.is_file():
        return set()
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return {_key(r) for r in rows}


def _overrides(items: list[str]) -> dict:
    """``--set name=value`` pairs as config overrides (numbers parsed)."""
    out = {}
    for item in items:
        name, _, value = item.partition("=")
        try:
            out[name] = int(value) if value.lstrip("-").isdigit() else float(value)
        except ValueError:
            out[name] = value
    return out


def report(path: Path) -> str:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    lines = [
        "| target | kind | start | boundary | config | vertices | start error | "
        "final error (P3) | flips | steps | s | meets |",
        "|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['target']} | {r['kind']} | {r['start']} | {r['boundary']} | "
            f"{_config_text(r['config'])} | {r['vertices']} "
            f"| {r['start_rel_error_p3']:.2e} | {r['rel_error_p3']:.2e} | {r['flipped']} | "
            f"{r['steps']} | {r['seconds']:.0f} | {'yes' if r['meets_target'] else 'no'} |"
        )
    default = [r for r in rows if not isinstance(r["config"], dict)]
    met = sum(r["meets_target"] for r in default)
    lines.append("")
    lines.append(
        f"defaults: {met} / {len(default)} pairs meet the target (P3 mean relative error "
        f"≤ {TARGET_ERROR:g}, no flipped triangle, ≤ {TARGET_SECONDS:g} s)."
    )
    return "\n".join(lines)


def _config_text(config) -> str:
    if not isinstance(config, dict):
        return "defaults"
    return ", ".join(f"{k}={v}" for k, v in sorted(config.items()))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--targets", nargs="+", default=list(TARGETS), choices=list(TARGETS))
    parser.add_argument("--starts", nargs="+", default=list(STARTS), choices=list(STARTS))
    parser.add_argument("--boundaries", nargs="+", default=["neumann", "dirichlet"],
                        choices=["neumann", "dirichlet"])  # fmt: skip
    parser.add_argument("--k", type=int, default=20)
    parser.add_argument("--triangles", type=int, default=650, help="start mesh: 1/max area")
    parser.add_argument("--out", type=Path, default=Path("docs/results/planar_suite/rows.jsonl"))
    parser.add_argument(
        "--set", nargs="*", default=[], metavar="NAME=VALUE",
        help="PlanarIsospectralizationConfig overrides (an ablation row)",
    )  # fmt: skip
    parser.add_argument("--report", action="store_true", help="print the table of --out only")
    args = parser.parse_args(argv)
    if args.report:
        print(report(args.out))
        return 0
    import torch

    torch.set_num_threads(1)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    done = done_pairs(args.out)
    overrides = _overrides(args.set)
    for boundary in args.boundaries:
        for start in args.starts:
            for target in args.targets:
                key = (target, start, boundary,
                       json.dumps(overrides, sort_keys=True) if overrides else "")  # fmt: skip
                if key in done:
                    continue
                row = run_pair(target, start, boundary, args.k, args.triangles, overrides)
                with args.out.open("a") as f:
                    f.write(json.dumps(row) + "\n")
                print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
