"""Decode-and-update latency of the spectrum explorer (target: ≤ 30 ms per update, ICT model).

    python benchmarks/bench_explorer.py --ckpt <run>/checkpoints/last.ckpt [--updates 200]
        [--threads 1] [--browser]

One update is what a slider move costs on the server: the slider's callback as viser runs
it (``handle.value = g`` calls the same callbacks as a page event) → μ = edit(λ) → D(π(μ))
and ρ(E(D(π(μ)))) → displacement and colours → GLB of the coloured mesh → mesh, plot and
status messages queued to the page. The low-pass gain alternates over ``--updates`` values
in [0.8, 1.2] after ``--warmup`` updates. Also timed alone: ``ExplorerSession.decode``
(the model's part). ``--browser`` keeps a headless Chromium (the system's) connected, so
every update is also serialised and sent to a live page while timing (sending runs on
viser's event-loop thread, in parallel with the next callback).

Prints a Markdown table (median and p95 in ms) with the machine's load average: wall time,
and the process's CPU time over the same interval (all its threads), which on a shared,
loaded machine approximates the wall time the update would take on an idle core.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import socket
import statistics
import tempfile
import time

import numpy as np
import torch

from spec2shape.explorer.app import ExplorerApp
from spec2shape.explorer.session import ExplorerSession
from spec2shape.runs import open_run


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stats(samples_s: list[float]) -> tuple[float, float]:
    ms = 1e3 * np.asarray(samples_s)
    return float(np.median(ms)), float(np.percentile(ms, 95))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ckpt", required=True, help="<run>/checkpoints/<name>.ckpt")
    parser.add_argument("--updates", type=int, default=200)
    parser.add_argument("--warmup", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    parser.add_argument("--browser", action="store_true", help="keep a headless page connected")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    run = open_run(args.ckpt)
    session = ExplorerSession.from_run(run, max_shapes=4)
    with tempfile.TemporaryDirectory() as tmp:
        app = ExplorerApp(session, port=_free_port(), save_dir=tmp, environment_map=False)
        page = contextlib.nullcontext()
        if args.browser:
            from spec2shape.explorer.browser import headless_page

            page = headless_page(app.url, 800, 600)
        load_before = os.getloadavg()
        try:
            with page:
                gains = np.linspace(0.8, 1.2, args.updates + args.warmup)
                samples = {key: [] for key in ("update", "update_cpu", "decode", "decode_cpu")}
                for i, g in enumerate(gains):
                    wall, cpu = time.perf_counter(), time.process_time()
                    app.low.value = float(g)  # the slider callback: decode + push
                    update = (time.perf_counter() - wall, time.process_time() - cpu)
                    wall, cpu = time.perf_counter(), time.process_time()
                    session.decode()
                    decode = (time.perf_counter() - wall, time.process_time() - cpu)
                    if i >= args.warmup:
                        for key, value in zip(samples, (*update, *decode), strict=True):
                            samples[key].append(value)
                n_pushed = app.updates
        finally:
            app.stop()
    load_after = os.getloadavg()
    assert n_pushed == len(gains) + 1, "every slider value must have decoded once"

    shape, cpu = session.current, platform.processor() or platform.machine()
    print(f"checkpoint: {args.ckpt}")
    print(
        f"model: k={session.k}, {shape.vertices.shape[0]} vertices, "
        f"{0 if session.faces is None else len(session.faces)} faces; torch "
        f"{torch.__version__}, {args.threads} thread(s); {cpu}"
        f", {os.cpu_count()} CPUs; browser connected: {args.browser}"
    )
    print(
        f"load average (1 min) before / after: {load_before[0]:.1f} / {load_after[0]:.1f}; "
        f"{len(samples['update'])} updates after {args.warmup} warm-up"
    )
    print()
    print("| step | wall median (ms) | wall p95 (ms) | CPU median (ms) | CPU p95 (ms) |")
    print("|---|---:|---:|---:|---:|")
    for name, key in [
        ("decode: μ, D(π(μ)), ρ(E(·)), displacement", "decode"),
        ("full update (slider callback → messages queued)", "update"),
    ]:
        (wall_median, wall_p95), (cpu_median, cpu_p95) = (
            _stats(samples[key]),
            _stats(samples[key + "_cpu"]),
        )
        print(f"| {name} | {wall_median:.2f} | {wall_p95:.2f} | {cpu_median:.2f} | {cpu_p95:.2f} |")
    print(f"\n(mean full update {1e3 * statistics.fmean(samples['update']):.2f} ms wall)")


if __name__ == "__main__":
    from spec2shape.cli import user_errors

    with user_errors("bench_explorer"):  # bad input: one message, exit status 2
        main()
