"""Latent refinement and the resumable Table 1 runner (isospectralization / hybrid rows)."""

import json

import numpy as np
import pytest
import torch
import trimesh

import spec2shape.evaluation.spectral_refinement as sr
from spec2shape.baselines import IsospectralizationConfig
from spec2shape.baselines.latent_refinement import refine_latent
from spec2shape.models import SpectralAutoencoder
from spec2shape.spectral import mesh_spectrum

MLP = "spec2shape.models.components.mlp."


@pytest.fixture(scope="module")
def tiny():
    """An untrained mesh model on a 42-vertex ellipsoid template, k = 6, latent 5."""
    torch.manual_seed(0)
    s = trimesh.creation.icosphere(1)
    v, f = np.asarray(s.vertices) * [1.0, 0.8, 0.6], np.asarray(s.faces)
    n, k, latent = len(v), 6, 5
    model = SpectralAutoencoder(
        encoder={"_target_": MLP + "MeshEncoder", "n_vertices": n, "dim": 3, "latent_dim": latent},
        decoder={"_target_": MLP + "MeshDecoder", "n_vertices": n, "dim": 3, "latent_dim": latent},
        pi={"_target_": MLP + "SpectralMLP", "in_features": k, "out_features": latent},
        rho={"_target_": MLP + "SpectralMLP", "in_features": latent, "out_features": k},
        k=k,
        latent_dim=latent,
        n_vertices=n,
        dim=3,
        shape_normalization="vertex",
    )
    rng = np.random.default_rng(0)
    shapes = v[None] * (1 + 0.05 * rng.standard_normal((20, 1, 3)))
    model.set_shape_stats(shapes)
    model.set_spectrum_stats(np.stack([mesh_spectrum(x, f, k=k, order=1) for x in shapes]))
    return model.double().eval(), v, f


def test_latent_refinement_matches_a_decoded_spectrum(tiny):
    model, _, f = tiny
    z_true = torch.full((5,), 0.3, dtype=torch.float64)
    with torch.no_grad():
        target = mesh_spectrum(model.decode(z_true[None])[0].numpy(), f, k=6, order=1)
    out = refine_latent(model, target, f, init=np.zeros(5), steps=40, lr=0.05, mass="consistent")
    assert min(out.misfits) < 0.05 * out.misfits[0]
    # The returned shape is the decoded best code, and its spectrum has that misfit.
    with torch.no_grad():
        np.testing.assert_allclose(
            out.vertices, model.decode(torch.tensor(out.latent)[None])[0].numpy(), atol=1e-12
        )
    lam = mesh_spectrum(out.vertices, f, k=6, order=1)
    assert np.mean(((lam - target) / target) ** 2) == pytest.approx(min(out.misfits), rel=1e-6)


def _inputs(model, v, f):
    rng = np.random.default_rng(3)
    truth = {r: v * (1 + 0.04 * rng.standard_normal(3)) for r in (7, 9)}
    targets = {(r, "full"): mesh_spectrum(x, f, k=6, order=3) for r, x in truth.items()}
    return {"faces": f, "mean_shape": v, "truth": truth, "targets": targets}


def test_runner_resumes_after_a_kill_and_skips_done_records(tiny, tmp_path, monkeypatch):
    model, v, f = tiny
    inputs = _inputs(model, v, f)
    cfg = IsospectralizationConfig(evals=(3, 6), steps=2)
    kw = dict(columns=["full"], iso_config=cfg, latent_steps=2, spectrum_order=1)
    log = tmp_path / "records.jsonl"
    real, calls = sr.isospectralize, []

    def killed_on_third_call(*a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(sr, "isospectralize", killed_on_third_call)
    with pytest.raises(KeyboardInterrupt):
        sr.run_refinement(model, inputs, log, **kw)
    first = [json.loads(line) for line in log.read_text().splitlines()]
    assert [(r["shape"], r["method"]) for r in first] == [
        (7, "ours"),
        (7, "iso_mean"),
        (7, "iso_hybrid"),
        (7, "latent"),
        (9, "ours"),
    ]
    with open(log, "a") as fh:
        fh.write('{"shape": 9, "col')  # torn write of the killed run
    calls.clear()
    monkeypatch.setattr(sr, "isospectralize", real)
    records = sr.run_refinement(model, inputs, log, **kw)
    keys = [sr.ResultLog.key(r) for r in records]
    assert len(keys) == len(set(keys)) == 8
    assert records[:5] == first  # kept, not recomputed
    lines = log.read_text().splitlines()
    assert len(lines) == 8 and all(json.loads(line) for line in lines)
    for r in records:
        x_err = r["error"]
        assert np.isfinite(x_err) and r["seconds"] >= 0 and r["spectrum_error"] >= 0
    ours = next(r for r in records if r["shape"] == 7 and r["method"] == "ours")
    with torch.no_grad():
        pred = model.shape_from_spectrum(torch.tensor(inputs["targets"][(7, "full")][None]))[0]
    assert ours["error"] == pytest.approx(((pred.numpy() - inputs["truth"][7]) ** 2).sum(1).mean())


def test_summarize_and_report(tmp_path):
    recs = [
        {"shape": s, "column": c, "method": m, "error": e, "seconds": t, "spectrum_error": 1.0}
        for s, c, m, e, t in [
            (1, "full", "ours", 1.0, 0.01),
            (1, "full", "iso_mean", 3.0, 10.0),
            (2, "full", "ours", 2.0, 0.03),
            (2, "full", "iso_mean", 5.0, 30.0),
            (3, "full", "ours", 9.0, 0.02),  # no iso_mean for shape 3: left out of the means
        ]
    ]
    out = sr.summarize(recs, ["full"])
    assert out["ours"]["full"] == 1.5 and out["iso_mean"]["full"] == 4.0
    assert out["_count"]["full"] == 2
    path = sr.write_refinement_report([recs], tmp_path, ["full"], length_unit_m=0.01, name="t")
    text = path.read_text()
    # 4 cm² = 4e-4 m²: 40 ×1e-5; one run, so no std
    assert "| Isospectralization (mean-shape init) (n=1) | 40.00 |" in text
    assert "| paper: Cosmo et al. (COMA) | – |" in text  # "out of memory" at full resolution
    assert "| paper: Ours (COMA) | 1.61 |" in text and (tmp_path / "t.csv").exists()


def test_bad_log_file(tmp_path):
    p = tmp_path / "x.jsonl"
    p.write_text("not json\n")
    with pytest.raises(ValueError, match="not JSON"):
        sr.ResultLog(p)


def test_report_over_seeds_is_mean_and_std_of_the_per_run_means(tmp_path):
    def rec(s, m, e):
        return {"shape": s, "column": "full", "method": m, "error": e, "seconds": 1.0}

    # Seed 1 has iso_mean (network-free); seeds 2, 3 only the network's methods.
    runs = [
        [
            rec(1, "ours", 1.0),
            rec(2, "ours", 3.0),
            rec(1, "iso_mean", 5.0),
            rec(2, "iso_mean", 7.0),
        ],
        [rec(1, "ours", 2.0), rec(2, "ours", 4.0)],
        [rec(1, "ours", 4.0), rec(2, "ours", 6.0)],
    ]
    out = sr.summarize_runs(runs, ["full"])
    # Per-run means 2, 3, 5: mean 10/3, sample std sqrt(((4/3)² + (1/3)² + (5/3)²) / 2).
    mean, std = out["ours"]["full"]
    assert mean == pytest.approx(10 / 3) and std == pytest.approx(np.sqrt(7 / 3))
    assert out["iso_mean"]["full"][0] == 6.0 and np.isnan(out["iso_mean"]["full"][1])
    assert out["_runs"] == {"ours": 3, "iso_mean": 1}
    text = sr.write_refinement_report(runs, tmp_path, ["full"], length_unit_m=1.0).read_text()
    assert f"| Ours D(π(λ)) (n=3) | {10 / 3 * 1e5:.2f} ± {np.sqrt(7 / 3) * 1e5:.2f} |" in text


def test_hybrid_config_is_the_hybrids_own(tiny, tmp_path):
    """With a step below round-off the hybrid cannot move: its result is D(π(μ)); iso_mean moves."""
    model, v, f = tiny
    inputs = _inputs(model, v, f)
    cfg = IsospectralizationConfig(evals=(3, 6), steps=3)
    records = sr.run_refinement(
        model,
        inputs,
        tmp_path / "r.jsonl",
        columns=["full"],
        methods=["ours", "iso_mean", "iso_hybrid"],
        iso_config=cfg,
        hybrid_config=IsospectralizationConfig(evals=(3, 6), steps=3, lr=1e-30),
        spectrum_order=None,
    )
    by = {(r["shape"], r["method"]): r["error"] for r in records}
    for s in (7, 9):
        assert by[(s, "iso_hybrid")] == pytest.approx(by[(s, "ours")], rel=1e-12)
        mean_error = ((inputs["mean_shape"] - inputs["truth"][s]) ** 2).sum(1).mean()
        assert by[(s, "iso_mean")] != pytest.approx(mean_error, rel=1e-9)  # iso_mean moved


def test_bench_report_only_remakes_the_tables_from_logs(tmp_path, capsys):
    """--report-only loads no model: seed logs are aggregated, columns read from the logs."""
    import importlib.util
    from pathlib import Path

    bench = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_isospectralization.py"
    spec = importlib.util.spec_from_file_location("bench_iso", bench)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    logs = []
    for i, errors in enumerate([(1.0, 2.0), (3.0, 4.0)]):
        log = sr.ResultLog(tmp_path / f"s{i}.jsonl")
        for column, e in zip(["res200", "full"], errors, strict=True):
            log.append({"shape": 1, "column": column, "method": "ours", "error": e, "seconds": 1.0})
        logs.append(str(log.path))
    module.main(
        [
            "--report-only",
            "--log",
            logs[0],
            "--seed-logs",
            logs[1],
            "--report-dir",
            str(tmp_path),
            "--length-unit-m",
            "1",
            "--name",
            "r",
        ]
    )
    text = (tmp_path / "r.md").read_text()
    # full: (2 + 4) / 2 = 3, std √2; res200: 2 ± √2; columns ordered full first.
    assert f"| Ours D(π(λ)) (n=2) | {3e5:.2f} ± {np.sqrt(2) * 1e5:.2f} | {2e5:.2f} ± " in text
    rows = (tmp_path / "r_records.csv").read_text().splitlines()
    assert len(rows) == 5 and rows[0].startswith("model,shape,column")
    with pytest.raises(SystemExit, match="no such result log: .*missing.jsonl"):
        module.main(
            ["--report-only", "--log", logs[0], "--seed-logs", str(tmp_path / "missing.jsonl")]
        )
    with pytest.raises(SystemExit, match="no such result log"):
        module.main(["--report-only", "--log", str(tmp_path / "none.jsonl")])


def test_vertex_correction_lowers_the_misfit_smoothly(tiny):
    from spec2shape.baselines.latent_refinement import correct_vertices

    _, v, f = tiny
    # Target: the spectrum of the template scaled by 1.1 (λ / 1.21), a smooth displacement.
    target = mesh_spectrum(1.1 * v, f, k=6, order=1)
    start = correct_vertices(v, f, target, steps=0, order=1, mass="consistent")
    np.testing.assert_array_equal(start.vertices, v)
    lam = mesh_spectrum(v, f, k=6, order=1)  # the misfit checked independently
    assert start.misfits == [pytest.approx(np.mean(((lam - target) / target) ** 2), rel=1e-6)]
    out = correct_vertices(v, f, target, steps=60, lr=5e-3, order=1, mass="consistent")
    assert min(out.misfits) < 0.1 * out.misfits[0]
    lam = mesh_spectrum(out.vertices, f, k=6, order=1)
    assert np.mean(((lam - target) / target) ** 2) == pytest.approx(min(out.misfits), rel=1e-6)


def test_vertex_correction_never_returns_a_folded_triangle(tiny, monkeypatch):
    """A large step folds triangles (the spectrum cannot see it): without the guard this
    setting returns folded ones, with it none is turned by more than 90°; the diffused
    parametrisation solves (I + τL) dX = U."""
    import torch

    from spec2shape.baselines import latent_refinement
    from spec2shape.baselines.isospectralization import MeshOperators
    from spec2shape.baselines.latent_refinement import _diffusion, correct_vertices

    _, v, f = tiny
    target = mesh_spectrum(1.1 * v, f, k=6, order=1)

    def folded(x):
        t, t0 = np.asarray(x)[f], np.asarray(v)[f]
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        n0 = np.cross(t0[:, 1] - t0[:, 0], t0[:, 2] - t0[:, 0])
        return int(((n * n0).sum(1) < 0).sum())

    wild = {"lr": 0.1, "smoothness": 0.0, "flip_barrier": 0.0}
    kw = {"steps": 20, "order": 1, "mass": "consistent"}
    for opts in (wild, {"lr": 5e-3, "diffusion": 3.0}):
        out = correct_vertices(v, f, target, **kw, **opts)
        assert folded(out.vertices) == 0, opts
    minimise = latent_refinement._minimise
    monkeypatch.setattr(latent_refinement, "_minimise",
                        lambda *a, feasible=None, **k: minimise(*a, **k))  # fmt: skip
    assert folded(correct_vertices(v, f, target, **kw, **wild).vertices) > 0  # the guard's job
    monkeypatch.undo()
    u = torch.as_tensor(np.random.default_rng(0).normal(size=v.shape))
    dx = _diffusion(MeshOperators(np.asarray(f), len(v)), 2.0)(u).numpy()
    edges = {
        tuple(sorted(e)) for t in np.asarray(f) for e in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))
    }
    lap = np.zeros((len(v), len(v)))
    for i, j in edges:  # the graph Laplacian D − A, built by hand
        lap[i, j] = lap[j, i] = -1.0
        lap[i, i] += 1.0
        lap[j, j] += 1.0
    np.testing.assert_allclose((np.eye(len(v)) + 2.0 * lap) @ dx, u.numpy(), atol=1e-10)


def test_refined_edit_starts_at_the_plain_decode_and_honours_the_edit_better(tiny):
    from spec2shape.apps import editing
    from spec2shape.apps.shape_from_spectrum import decode_spectrum

    model, v, f = tiny
    lam = mesh_spectrum(v, f, k=6, order=1)
    band = (1, 3, 0.8)
    kw = dict(fem_order=1, lr=0.05, vertex_lr=5e-3)
    still = editing.refine_edit(model, lam, [band], f, latent_steps=0, vertex_steps=0, **kw)
    np.testing.assert_allclose(still["vertices"], decode_spectrum(model, still["mu"]), atol=1e-6)
    # "relative": the unedited decode's own spectrum times the requested gains.
    own = mesh_spectrum(decode_spectrum(model, lam), f, k=6, order=1)
    np.testing.assert_allclose(still["target"], own * [0.8, 0.8, 0.8, 1, 1, 1], rtol=1e-6)
    out = editing.refine_edit(model, lam, [band], f, latent_steps=20, vertex_steps=40, **kw)
    assert min(out["misfits_vertex"]) < 0.5 * out["misfits_latent"][0]
    plain = editing.check_edit(mesh_spectrum(out["plain"], f, k=6, order=1), own, [band])[0]
    refined = editing.check_edit(mesh_spectrum(out["vertices"], f, k=6, order=1), own, [band])[0]
    assert abs(refined.share - 1) < abs(plain.share - 1)
    absolute = editing.refine_edit(model, lam, [band], f, target="absolute", latent_steps=0,
                                   vertex_steps=0, **kw)  # fmt: skip
    np.testing.assert_array_equal(absolute["target"], absolute["mu"])
    with pytest.raises(ValueError, match="target must be one of"):
        editing.refine_edit(model, lam, [band], f, target="exact", **kw)


def test_rest_drift_hand_computed():
    from spec2shape.apps.editing import rest_drift

    edited, unedited = np.array([0.8, 0.8, 1.1, 1.0]), np.ones(4)
    assert rest_drift(edited, unedited, [(1, 2, 0.8)]) == pytest.approx(0.05)
    assert rest_drift(edited, unedited, [(1, 2, 0.8), (3, 3, 1.0)]) == pytest.approx(0.05)
    assert np.isnan(rest_drift(edited, unedited, [(1, 4, 1.2)]))
