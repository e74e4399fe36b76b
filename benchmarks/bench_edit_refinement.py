"""Spectrum edits with the exact spectrum in the loop: honoured fraction, drift, speed (issue 31).

    OMP_NUM_THREADS=1 python benchmarks/bench_edit_refinement.py --model ict_face \
        [--presets low_pass band_pass] [--shapes 8] [--set fem_order=1 latent_steps=40 ...] \
        [--out docs/results/editing/refinement_rows.jsonl] [--report]

``--model`` is a shipped model's name (``ict_face``, ``synthetic``) or a checkpoint path
(``--label`` names it in the table). For each of the first ``--shapes`` test shapes of the
model's data (every ``--every``-th, to spread them over a test subject's sequences) and each
preset of ``docs/applications.md`` (the paper's low-pass λ1..λ12 × 0.8 and band-pass
λ19..λ30 × 1.2) the runner edits λ, runs :func:`spec2shape.apps.editing.refine_edit` with the
given options (``--set name=value``: any keyword of ``refine_edit``; ``fem_order`` is the
Lagrange degree *in the loop*) and checks the result with the data's own spectrum (cubic FEM
for every shipped dataset, :func:`~spec2shape.apps.shape_from_spectrum.recomputed_spectrum`)
against the unedited decode ``D(π(λ))``'s — the check of ``app=editing``, whatever degree ran
in the loop. Per row: the band's realised share of the requested change and verdict, whether
the refined mesh's spectrum is closer to μ than the unedited decode's (Σ|Δλ|/λ), the
triangles folded over against D(π(μ)) (normal turned by more than 90°: the spectrum cannot
see them), the rest-of-spectrum drift and the unedited decode's own error on the same
eigenvalues (mean |s_i/λ_i − 1| over the unedited indices: the drift must stay below it),
the steps and seconds. Rows are appended to ``--out`` as soon as each is done, so an interrupted run
resumes. ``--report`` prints, per (model, preset, options), the fractions that meet issue
31's three criteria, the unfolded results and the median seconds per edit.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

PRESETS = ("low_pass", "band_pass")
HONOURED = (0.8, 1.2)


def _parse_value(text: str):
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def _options(items: list[str]) -> dict:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--set {item!r}: expected name=value (a refine_edit keyword).")
        out[name] = _parse_value(value)
    return out


def _open(model: str):
    from spec2shape.runs import open_run
    from spec2shape.runs.pretrained import PRETRAINED

    run = open_run(pretrained=model) if model in PRETRAINED else open_run(ckpt_path=model)
    return run, run.data()


def run_case(run, data, row: int, preset: str, options: dict) -> dict:
    from spec2shape.apps import editing
    from spec2shape.apps.shape_from_spectrum import recomputed_spectrum, spectral_error

    k = run.k
    band = getattr(editing, preset)(k)
    lam = np.asarray(data.evals[row], dtype=np.float64)

    def exact(vertices):
        return recomputed_spectrum(vertices, data.faces, k, data.settings)

    base = exact(editing.decode_edit(run.model, lam, [])["vertices"])
    t0 = time.perf_counter()
    ref = editing.refine_edit(run.model, lam, [band], data.faces, **options)
    seconds = time.perf_counter() - t0
    out = {"flipped_vs_plain": flipped(ref["plain"], ref["vertices"], data.faces)}
    for name, verts in (("plain", ref["plain"]), ("refined", ref["vertices"])):
        s = exact(verts)
        check = editing.check_edit(s, base, [band])[0]
        out[name] = {
            "share": check.share,
            "verdict": check.verdict,
            "distance_to_mu": spectral_error(s, ref["mu"]),
            "rest_drift": editing.rest_drift(s, base, [band]),
        }
    rest = np.ones(k, dtype=bool)
    rest[band.start - 1 : band.stop] = False
    return {
        "row": int(row),
        "preset": preset,
        "band": [band.start, band.stop, band.gain],
        "unedited_distance_to_mu": spectral_error(base, ref["mu"]),
        "unedited_own_error_rest": float(np.mean(np.abs(base[rest] / lam[rest] - 1.0))),
        **out,
        "steps": ref["steps"],
        "seconds": seconds,
    }


def flipped(reference, vertices, faces) -> int:
    """Triangles whose normal turned by more than 90° from ``reference``'s (folded over)."""

    def normals(v):
        t = np.asarray(v, dtype=np.float64)[faces]
        return np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])

    return int(((normals(reference) * normals(vertices)).sum(1) < 0).sum())


def _key(row: dict) -> tuple:
    return (row["model"], row["preset"], row["row"], json.dumps(row["options"], sort_keys=True))


def done_keys(path: Path) -> set:
    if not path.exists():
        return set()
    return {_key(json.loads(line)) for line in path.read_text().splitlines() if line.strip()}


def _meets(r: dict) -> tuple[bool, bool, bool, bool]:
    ref = r["refined"]
    return (
        ref["verdict"] == "honoured",
        ref["distance_to_mu"] < r["unedited_distance_to_mu"],
        ref["rest_drift"] < r["unedited_own_error_rest"],
        r.get("flipped_vs_plain", -1) == 0,  # rows from before the count: unknown, not met
    )


def report(path: Path) -> str:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["model"], r["preset"], _options_text(r["options"])), []).append(r)
    lines = [
        "| model | preset | options | shapes | plain honoured | refined honoured | closer to μ "
        "| drift < own error | no flipped triangle | all four | share (median) | drift (median) "
        "| s / edit (median) |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for (model, preset, opts), rs in sorted(groups.items()):
        n = len(rs)
        meets = np.array([_meets(r) for r in rs])
        plain = sum(r["plain"]["verdict"] == "honoured" for r in rs)
        lines.append(
            f"| {model} | {preset} | {opts} | {n} | {plain}/{n} | {meets[:, 0].sum()}/{n} "
            f"| {meets[:, 1].sum()}/{n} | {meets[:, 2].sum()}/{n} | {_flips(rs)} "
            f"| {meets.all(1).sum()}/{n} "
            f"| {statistics.median(r['refined']['share'] for r in rs):.2f} "
            f"| {statistics.median(r['refined']['rest_drift'] for r in rs):.4f} "
            f"| {statistics.median(r['seconds'] for r in rs):.1f} |"
        )
    return "\n".join(lines) + "\n"


def _flips(rs: list[dict]) -> str:
    known = [r["flipped_vs_plain"] for r in rs if "flipped_vs_plain" in r]
    if not known:
        return "not counted"
    return f"{sum(k == 0 for k in known)}/{len(known)}"


def _options_text(options: dict) -> str:
    return " ".join(f"{k}={v}" for k, v in sorted(options.items())) or "(defaults)"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default="ict_face", help="shipped model name or ckpt path")
    parser.add_argument("--label", help="the model's name in the rows (default: --model)")
    parser.add_argument("--presets", nargs="+", default=list(PRESETS), choices=PRESETS)
    parser.add_argument("--shapes", type=int, default=8, help="first N test shapes")
    parser.add_argument("--every", type=int, default=1,
                        help="take every n-th test shape (spread over sequences)")  # fmt: skip
    parser.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE",
                        help="refine_edit keywords, e.g. fem_order=1 latent_steps=40")  # fmt: skip
    parser.add_argument(
        "--out", type=Path, default=Path("docs/results/editing/refinement_rows.jsonl")
    )
    parser.add_argument("--report", action="store_true", help="print the table of --out only")
    args = parser.parse_args(argv)
    if args.report:
        print(report(args.out), end="")
        return 0
    import torch

    torch.set_num_threads(1)
    options = _options(args.set)
    label = args.label or args.model
    run, data = _open(args.model)
    done = done_keys(args.out)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    rows = data.rows("test")[:: args.every][: args.shapes]
    for preset in args.presets:
        for row in rows:
            meta = {"model": label, "preset": preset, "row": int(row), "options": options}
            if _key(meta) in done:
                continue
            result = run_case(run, data, int(row), preset, options)
            result.update(meta, machine=platform.node(), utc=time.strftime("%FT%TZ", time.gmtime()))
            with args.out.open("a") as fh:
                fh.write(json.dumps(result) + "\n")
            ref = result["refined"]
            print(f"{label} {preset} row {row}: share {ref['share']:.2f} ({ref['verdict']}), "
                  f"drift {ref['rest_drift']:.4f} vs own {result['unedited_own_error_rest']:.4f}, "
                  f"{result['seconds']:.1f} s", flush=True)  # fmt: skip
    print(report(args.out), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
