"""CPU seconds per shape of the default's spectra (mesh_spectrum, P3, one process, one thread).

    OMP_NUM_THREADS=1 python docs/results/synthetic/spectrum_cost.py [--shapes 20] [--repeats 5]

Process CPU time (time.process_time) of λ1..λK for the first --shapes tubes of the default
family, --repeats times; prints each repeat's mean per shape and their median. CPU time, not
wall time, so that it estimates the idle-machine cost on a shared machine (contention still
inflates it somewhat).
"""

from __future__ import annotations

import argparse
import statistics
import time

from spec2shape.sources.synthetic import SyntheticConfig, generate_synthetic
from spec2shape.spectral import mesh_spectrum


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--shapes", type=int, default=20)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--K", type=int, default=30)
    p.add_argument("--order", type=int, default=3)
    args = p.parse_args()
    t = time.process_time()
    data = generate_synthetic(SyntheticConfig(n_styles=args.shapes))
    gen = (time.process_time() - t) / args.shapes
    per = []
    for _ in range(args.repeats):
        t = time.process_time()
        for v in data["vertices"]:
            mesh_spectrum(v, data["faces"], k=args.K, order=args.order)
        per.append((time.process_time() - t) / args.shapes)
    print(
        f"generation {gen:.4f} CPU-s/shape; spectra K={args.K} P{args.order}: "
        f"{' '.join(f'{x:.4f}' for x in per)} CPU-s/shape, median {statistics.median(per):.4f}"
    )


if __name__ == "__main__":
    main()
