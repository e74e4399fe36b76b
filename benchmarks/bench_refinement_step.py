"""One step of the exact-spectrum refinement: what it costs per Lagrange degree (issue 31).

    OMP_NUM_THREADS=1 python benchmarks/bench_refinement_step.py --model ict_face [--model …] \
        [--repeats 7]

For each model (a shipped name or a checkpoint path) the decoded mesh of its first test
shape, ``D(π(λ))``, goes through one refinement step as :func:`refine_latent` runs it —
decode the code, the FEM eigenvalues λ1..λk of the mesh (:func:`fem_eigenvalues`, consistent
mass, the loop's tolerance 1e-6), the relative misfit, backward to the code — at P1, P2 and
P3. Printed per degree: the median wall time of ``--repeats`` steps (after one warm-up),
the eigensolve alone, and the largest relative difference of the eigenvalues to P3's (what a
lower degree costs in accuracy). One torch thread; run on an idle machine.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

from bench_edit_refinement import _open  # shipped name or checkpoint → (run, data)


def step_times(run, data, repeats: int) -> list[dict]:
    import torch

    from spec2shape.baselines.latent_refinement import relative_misfit
    from spec2shape.spectral.autograd import fem_eigenvalues

    model, k, faces = run.model, run.k, data.faces
    lam = torch.as_tensor(np.asarray(data.evals[data.rows("test")[0]], dtype=np.float64))
    with torch.no_grad():
        z0 = model.spectrum_to_latent(lam[None].to(model.dtype))[0]
    rows, reference = [], None
    for order in (3, 2, 1):
        z = z0.clone().requires_grad_(True)

        def one_step(z=z, order=order):
            x = model.decode(z[None])[0].double()
            t0 = time.perf_counter()
            evals = fem_eigenvalues(x, faces, k, order=order, mass="consistent", tol=1e-6)
            solve = time.perf_counter() - t0
            relative_misfit(evals, lam).backward()
            return evals.detach().numpy(), solve

        one_step()  # warm-up
        walls, solves = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            evals, solve = one_step()
            walls.append(time.perf_counter() - t0)
            solves.append(solve)
        reference = evals if reference is None else reference
        rows.append({
            "order": order,
            "step_s": statistics.median(walls),
            "solve_s": statistics.median(solves),
            "max_rel_diff_to_p3": float(np.max(np.abs(evals / reference - 1.0))),
        })  # fmt: skip
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", action="append", help="shipped name or ckpt path (repeat)")
    parser.add_argument("--label", action="append", help="names of the models in the table")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    models = args.model or ["ict_face"]
    labels = args.label or models
    print(f"# {platform.node()}, {platform.processor() or platform.machine()}, torch "
          f"{torch.__version__}, {time.strftime('%F %H:%M UTC', time.gmtime())}")  # fmt: skip
    print("| model | vertices | degree | step (median, s) | eigensolve (s) | max |λ/λ_P3 − 1| |")
    print("|---|---:|---:|---:|---:|---:|")
    for model, label in zip(models, labels, strict=False):
        run, data = _open(model)
        for r in step_times(run, data, args.repeats):
            print(f"| {label} | {data.vertices.shape[1]} | P{r['order']} | {r['step_s']:.3f} "
                  f"| {r['solve_s']:.3f} | {r['max_rel_diff_to_p3']:.1e} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
