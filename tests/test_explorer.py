"""The spectrum explorer: one update against the model, inputs, saving, errors.

A tiny run (ellipsoids with their cubic-FEM spectra, a mesh MLP trained for a few hundred
steps) is built once per module in a temporary directory, laid out as ``src/train.py``
leaves it. The browser test drives ``src/explore.py`` in Debian's Chromium through Playwright.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from helpers.runs import save_run
from spec2shape.apps.editing import Band, edit_spectrum, low_pass
from spec2shape.explorer import ExplorerSession
from spec2shape.explorer.app import ExplorerApp, displacement_colors
from spec2shape.explorer.browser import (
    CHROMIUM_HINT,
    find_chromium,
    headless_page,
    slider,
    status_update,
)
from spec2shape.geometry.io import load_mesh, save_mesh
from spec2shape.runs import open_run
from spec2shape.spectral import mesh_spectrum, point_cloud_spectrum

ROOT = Path(__file__).resolve().parents[1]

MLP = "spec2shape.models.components.mlp."
K, LATENT = 8, 4


def make_tiny_run(root):
    """Ellipsoids (axes in [0.6, 1.4]) with their cubic-FEM λ1..λ8, 24 train / 4 test, and a
    mesh MLP trained on them: ``root/checkpoints/last.ckpt`` + ``root/.hydra/config.yaml``."""
    import pytorch_lightning as pl
    import trimesh

    from spec2shape.data.datamodules import SpectralDataModule
    from spec2shape.data.store import write_dataset
    from spec2shape.models import SpectralAutoencoder

    ico = trimesh.creation.icosphere(subdivisions=2)
    axes = np.random.default_rng(0).uniform(0.6, 1.4, size=(28, 3))
    vertices = axes[:, None, :] * ico.vertices[None]
    evals = np.stack([mesh_spectrum(v, ico.faces, k=K) for v in vertices])
    write_dataset(
        root / "ellipsoids.h5",
        vertices=vertices,
        faces=ico.faces,
        K=K,
        split=["train"] * 24 + ["test"] * 4,
        evals=evals,
        evals_meta={"order": 3, "normalize": "none"},
    )
    n = len(ico.vertices)
    mesh = {"n_vertices": n, "dim": 3, "latent_dim": LATENT}
    spectral = {"_target_": MLP + "SpectralMLP", "hidden": [32, 32]}
    torch.manual_seed(0)
    model = SpectralAutoencoder(
        encoder={"_target_": MLP + "MeshEncoder", "hidden": [64], **mesh},
        decoder={"_target_": MLP + "MeshDecoder", "hidden": [64], **mesh},
        pi={**spectral, "in_features": K, "out_features": LATENT},
        rho={**spectral, "in_features": LATENT, "out_features": K},
        optimizer={"_target_": "torch.optim.Adam", "lr": 3e-3, "_partial_": True},
        k=K,
        latent_dim=LATENT,
        n_vertices=n,
        shape_normalization="vertex",
        alpha=1.0,
    )
    dm = SpectralDataModule(root / "ellipsoids.h5", k=K, batch_size=8)
    trainer = pl.Trainer(
        max_steps=300,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        num_sanity_val_steps=0,
    )
    trainer.fit(model, datamodule=dm)
    save_run(root, model, "ellipsoids.h5", K, trainer=trainer)
    return root


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return make_tiny_run(tmp_path_factory.mktemp("explorer_run"))


@pytest.fixture()
def session(run_dir):
    return ExplorerSession.from_run(open_run(run_dir / "checkpoints" / "last.ckpt"))


def test_update_is_the_models_forward_pass(session):
    lam = session.current.evals
    session.edit.low_pass, session.edit.gains[K - 1] = 0.7, 1.3
    mu = edit_spectrum(lam, [low_pass(K, gain=0.7), Band(K, K, 1.3)])
    # Independent: λ1..λ12 (all of k=8) × 0.7, then λ8 × 1.3; the order is kept.
    np.testing.assert_allclose(mu, lam * np.r_[[0.7] * (K - 1), 0.7 * 1.3])
    decoded = session.decode()
    np.testing.assert_allclose(decoded.mu, mu)
    with torch.no_grad():
        x = session.model.shape_from_spectrum(torch.tensor(mu[None], dtype=torch.float32))[0]
        rho = session.model.spectrum_from_shape(x[None])[0]
    np.testing.assert_allclose(decoded.vertices, x.numpy(), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(decoded.rho, rho.numpy(), rtol=1e-5)
    ref = session.current.vertices
    np.testing.assert_allclose(decoded.displacement, np.linalg.norm(x.numpy() - ref, axis=1))
    # The trained model follows the spectrum: lowering all eigenvalues grows the shape.
    session.reset()
    base = session.decode()
    assert np.ptp(decoded.vertices, axis=0).prod() > np.ptp(base.vertices, axis=0).prod()


def test_interpolation_ends_and_midpoint(session):
    names = list(session.shapes)
    a, b = session.shapes[names[0]], session.shapes[names[1]]
    model = session.model
    with torch.no_grad():
        z = model.spectrum_to_latent(torch.tensor(np.stack([a.evals, b.evals])).float())
        mid_latent = model.decode(z.mean(0, keepdim=True))[0].numpy()
        at_b = model.decode(z[1:])[0].numpy()
        mid_evals = model.shape_from_spectrum(torch.tensor((a.evals + b.evals)[None] / 2).float())[
            0
        ].numpy()
    session.edit.other = b.name
    for space, t, want in [("latent", 0.5, mid_latent), ("latent", 1.0, at_b)]:
        session.edit.space, session.edit.t = space, t
        np.testing.assert_allclose(session.decode().vertices, want, atol=1e-5)
    session.edit.space, session.edit.t = "eigenvalue", 0.5
    out = session.decode()
    np.testing.assert_allclose(out.mu, (a.evals + b.evals) / 2)
    np.testing.assert_allclose(out.vertices, mid_evals, atol=1e-5)


def test_loaded_mesh_gets_the_datasets_spectrum(session, tmp_path):
    shape = session.current
    path = tmp_path / "face.ply"
    save_mesh(path, shape.vertices, shape.faces)
    loaded = session.load_file(path)
    assert session.current is loaded and loaded.in_template
    # Recomputed from the file with the dataset's FEM settings: the stored λ.
    np.testing.assert_allclose(loaded.evals, shape.evals, rtol=1e-5)  # file λ are float32
    # A mesh off the template: displacement to the nearest input vertex.
    other = tmp_path / "coarse.off"
    save_mesh(other, shape.vertices[:, [1, 0, 2]], shape.faces[:, ::-1])
    moved = session.load_file(other)
    assert not moved.in_template
    np.testing.assert_allclose(
        moved.evals, mesh_spectrum(moved.vertices, moved.faces, k=K), rtol=1e-8
    )
    decoded = session.decode()
    nearest = np.linalg.norm(decoded.vertices[:, None] - moved.vertices[None], axis=2).min(1)
    np.testing.assert_allclose(decoded.displacement, nearest, rtol=1e-6)


def test_point_cloud_file_and_bad_files(session, tmp_path):
    pts = session.current.vertices
    np.save(tmp_path / "cloud.npy", pts)
    cloud = session.load_file(tmp_path / "cloud.npy")
    np.testing.assert_allclose(cloud.evals, point_cloud_spectrum(pts, k=K))
    assert cloud.faces is None
    with pytest.raises(FileNotFoundError, match="missing.ply"):
        session.load_file(tmp_path / "missing.ply")
    (tmp_path / "notes.txt").write_text("not a mesh")
    with pytest.raises(ValueError, match=r"notes\.txt: could not be read as eigenvalues"):
        session.load_file(tmp_path / "notes.txt")
    (tmp_path / "broken.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    with pytest.raises(ValueError, match="broken.obj:4: face index '9'"):
        session.load_file(tmp_path / "broken.obj")


def test_save_writes_the_decoded_mesh_and_spectrum(session, tmp_path):
    session.edit.band = (2, 5, 1.25)
    decoded = session.decode()
    ply, npy = session.save(decoded, tmp_path / "out", "shape")
    v, f = load_mesh(ply)
    np.testing.assert_allclose(v, decoded.vertices, rtol=1e-6)
    np.testing.assert_array_equal(f, session.faces)
    np.testing.assert_array_equal(np.load(npy), decoded.mu)
    lam = session.current.evals
    np.testing.assert_allclose(np.load(npy), np.sort(lam * np.r_[1, [1.25] * 4, 1, 1, 1]))


def test_app_refresh_and_reset(session, tmp_path):
    app = ExplorerApp(session, port=_free_port(), save_dir=tmp_path)
    try:
        assert app.url.startswith("http://127.0.0.1:") and app.updates == 1
        app.low.value = 0.8  # as a page would set it: the callback decodes once
        assert app.updates == 2 and session.edit.low_pass == pytest.approx(0.8)
        np.testing.assert_allclose(app.last_decoded.mu, session.current.evals * 0.8)
        app.reset()
        assert app.updates == 3 and app.low.value == 1.0 and session.edit.low_pass == 1.0
    finally:
        app.stop()


def test_displacement_colors_span_the_colormap():
    c = displacement_colors(np.array([0.0, 0.5, 1.0, 7.0]), vmax=1.0)
    assert c.dtype == np.uint8 and c.shape == (4, 3)
    np.testing.assert_array_equal(c[2], c[3])  # clipped at vmax
    assert c[0].tolist() == [68, 1, 84]  # viridis(0)


def test_missing_checkpoint_and_dataset_errors(run_dir, tmp_path):
    from hydra import compose, initialize_config_dir

    from spec2shape.explorer.run import build_app

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("explore", overrides=[f"explore.out={tmp_path}", "ckpt_path=x"])
    assert cfg.explore.host == "127.0.0.1"  # localhost unless asked otherwise
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        old = compose("explore", overrides=[f"explore.save_dir={tmp_path}", "ckpt_path=x"])
    with pytest.raises(ValueError, match="explore.save_dir is spelled explore.out now"):
        build_app(old)
    cfg.ckpt_path = str(tmp_path / "nope.ckpt")
    with pytest.raises(FileNotFoundError, match="nope.ckpt"):
        build_app(cfg)
    (tmp_path / "junk.ckpt").write_bytes(b"not a checkpoint")
    cfg.ckpt_path = str(tmp_path / "junk.ckpt")
    with pytest.raises(ValueError, match="junk.ckpt"):
        build_app(cfg)
    cfg.ckpt_path = str(run_dir / "checkpoints" / "last.ckpt")
    cfg.data = {"path": str(tmp_path / "moved.h5")}
    with pytest.raises(FileNotFoundError, match="moved.h5"):
        build_app(cfg)


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Server:
    """A running ``src/explore.py`` (see :func:`_explorer_server`)."""

    url: str
    log_path: Path
    exit_code: int | None = None


@contextlib.contextmanager
def _explorer_server(args: list[str], tmp_path: Path):
    """Start ``python src/explore.py <args>`` on a free port, wait for its URL, and on exit stop
    it with SIGTERM (the exit code is recorded on the yielded object)."""
    port, log_path = _free_port(), tmp_path / "explore.log"
    command = [
        sys.executable,
        "src/explore.py",
        f"explore.port={port}",
        f"hydra.run.dir={tmp_path / 'hydra'}",
        "explore.environment_map=false",
        *args,
    ]  # fmt: skip  (no environment map: lighter for software WebGL)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    out = _Server()
    out.log_path = log_path
    with open(log_path, "w") as log_file:
        server = subprocess.Popen(
            command, cwd=ROOT, stdout=log_file, stderr=subprocess.STDOUT, env=env
        )
    try:
        url, deadline = None, time.monotonic() + 300
        while url is None and time.monotonic() < deadline and server.poll() is None:
            time.sleep(0.5)
            url = re.search(r" at (http://127\.0\.0\.1:\d+)", log_path.read_text())
        assert url, f"the explorer did not start (exit {server.poll()}):\n{log_path.read_text()}"
        out.url = url.group(1)
        yield out
    finally:
        server.send_signal(signal.SIGTERM)
        try:
            out.exit_code = server.wait(timeout=180)  # teardown is slow on a loaded machine
        except subprocess.TimeoutExpired:
            server.kill()
            raise


# The control panel's box: the ancestor of a slider label that also holds the status badge.
_PANEL_BOX = """() => {
  let e = [...document.querySelectorAll('label')].find(l => l.textContent.includes('low-pass'));
  while (e && !e.textContent.includes('Connected')) e = e.parentElement;
  const r = e.getBoundingClientRect();
  return [r.left, r.top, r.right, r.bottom].map(Math.round);
}"""


def _scene(page) -> np.ndarray:
    """Screenshot with the control panel painted white: only the 3D scene's pixels."""
    x0, y0, x1, y1 = page.evaluate(_PANEL_BOX)
    shot = np.array(Image.open(io.BytesIO(page.screenshot())).convert("RGB"), dtype=np.int16)
    shot[max(y0, 0) : y1 + 1, max(x0, 0) : x1 + 1] = 255
    return shot


def _settled(page, timeout: float = 300.0) -> np.ndarray:
    """The scene once the coloured (decoded) mesh is drawn and two shots 1 s apart agree."""
    last, deadline = None, time.monotonic() + timeout
    while time.monotonic() < deadline:
        shot = _scene(page)
        coloured = (shot.max(axis=2) - shot.min(axis=2) > 60).mean()
        if last is not None and coloured > 1e-3 and (np.abs(shot - last).max(2) > 8).mean() < 1e-4:
            return shot
        last = shot
        time.sleep(1.0)
    raise AssertionError("the decoded mesh did not appear / settle on the page")


@pytest.mark.slow
def test_explorer_page_in_headless_chromium(run_dir, tmp_path):
    if find_chromium() is None:
        pytest.skip(CHROMIUM_HINT)
    saved, ckpt = tmp_path / "saved", run_dir / "checkpoints" / "last.ckpt"
    with _explorer_server([f"ckpt_path={ckpt}", f"explore.out={saved}"], tmp_path) as server:
        with headless_page(server.url, 1200, 800) as page:
            before = _settled(page)
            Image.fromarray(before.astype(np.uint8)).save(tmp_path / "before.png")
            n = status_update(page)
            slider(page, "low-pass gain").press("Home")  # gain 1 → 0.5 on λ1..λ8 (all of k=8)
            page.get_by_text(f"update {n + 1}").first.wait_for()
            after = _settled(page)
            Image.fromarray(after.astype(np.uint8)).save(tmp_path / "after.png")
            page.get_by_role("button", name="save").click()
            deadline = time.monotonic() + 30
            while len(list(saved.glob("*"))) < 2 and time.monotonic() < deadline:
                time.sleep(0.2)
        changed = (np.abs(after - before).max(axis=2) > 30).mean()
        assert changed > 2e-3, f"the rendered scene did not change ({changed:.2%} of pixels)"
        # The server decoded D(π(μ)) for the slider's μ = 0.5 λ: check against the model.
        (ply,), (npy,) = saved.glob("*.ply"), saved.glob("*_mu.npy")
        run = open_run(ckpt)
        lam = run.datamodule("test").test_dataloader().dataset[0]["evals"].double().numpy()
        mu = np.load(npy)
        np.testing.assert_allclose(mu, 0.5 * lam)
        with torch.no_grad():
            want = run.model.shape_from_spectrum(torch.tensor(mu[None]).float())[0].numpy()
        np.testing.assert_allclose(load_mesh(ply)[0], want, rtol=1e-5, atol=1e-6)
    log = server.log_path.read_text()
    assert server.exit_code == 0 and "explorer stopped" in log, log


def test_style_transfer_action_adds_the_eq8_result(session):
    """The page's style-transfer button: pose = current input, style = interpolation target."""
    from spec2shape.apps.style_transfer import style_transfer as eq8
    from spec2shape.explorer.actions import style_transfer

    with pytest.raises(ValueError, match="choose the style shape"):
        style_transfer(session)
    names = list(session.shapes)
    pose, style = session.shapes[names[0]], session.shapes[names[1]]
    session.edit.other = style.name
    added = style_transfer(session, w=1.0, steps=20)
    want = eq8(session.model, style.evals, pose.vertices, w=1.0, steps=20)
    assert session.current is added and added.in_template
    np.testing.assert_allclose(added.vertices, want.vertices, atol=1e-6)
    np.testing.assert_allclose(
        added.evals,
        mesh_spectrum(
            want.vertices,
            pose.faces,
            k=session.k,
            order=session.settings.order,
            normalize=session.settings.normalize,
        ),
        rtol=1e-8,
    )
    assert session.decode().vertices.shape == pose.vertices.shape


def test_edit_checks_say_whether_rho_follows_each_band(session):
    from spec2shape.apps.editing import check_edit

    session.edit.low_pass = 0.7
    decoded = session.decode()
    with torch.no_grad():
        lam = torch.tensor(session.current.evals[None], dtype=torch.float32)
        base = session.model.spectrum_from_shape(session.model.shape_from_spectrum(lam))[0]
    (got,) = session.edit_checks(decoded)
    (want,) = check_edit(decoded.rho, base.double().numpy(), [low_pass(K, gain=0.7)])
    assert got.band.gain == 0.7 and got.verdict == want.verdict
    np.testing.assert_allclose(got.realised, np.mean(decoded.rho / base.double().numpy()))
    session.reset()
    assert session.edit_checks(session.decode()) == []  # no edit, nothing to check


def test_colour_scale_is_fitted_to_the_first_decoded_shape_of_each_input(session, tmp_path):
    app = ExplorerApp(session, port=_free_port(), save_dir=tmp_path)
    try:
        first = app.last_decoded.displacement.max()
        assert app.color_max == pytest.approx(first, rel=1e-12)
        app.low.value = 0.6  # an edit keeps the scale
        assert app.color_max == pytest.approx(first, rel=1e-12)
        app.shape.value = list(session.shapes)[1]  # another input: refitted to its decode
        assert app.color_max == pytest.approx(app.last_decoded.displacement.max(), rel=1e-12)
    finally:
        app.stop()
    fixed = ExplorerApp(session, port=_free_port(), save_dir=tmp_path, color_scale=0.05)
    try:
        assert fixed.color_max == pytest.approx(0.05 * fixed._diagonal)
    finally:
        fixed.stop()


def test_synthetic_tubes_get_the_note_on_what_the_spectrum_cannot_tell(tmp_path):
    from spec2shape.explorer.app import SYNTHETIC_NOTE

    tubes = ExplorerSession.from_run(open_run(pretrained="synthetic"))
    assert tubes.source == "spec2shape.sources.synthetic.prepare_synthetic"
    app = ExplorerApp(tubes, port=_free_port(), save_dir=tmp_path)
    try:
        assert app.note == SYNTHETIC_NOTE and "isometr" in SYNTHETIC_NOTE
    finally:
        app.stop()
    faces = ExplorerSession.from_run(open_run(pretrained="ict_face"))
    app = ExplorerApp(faces, port=_free_port(), save_dir=tmp_path)
    try:
        assert app.note == ""
    finally:
        app.stop()


# The x readout of the plot's legend (the "i" series) with the cursor over the plot.
_LEGEND_X = """() => {
  const cell = document.querySelector('.uplot .u-legend .u-series:first-child .u-value');
  return cell ? cell.textContent : null;
}"""
# uPlot draws its axes on a canvas: record every text drawn with its alignment (the x axis
# centres its tick labels, the y axis right-aligns them).
_RECORD_CANVAS_TEXT = """
window.__canvasText = [];
const fillText = CanvasRenderingContext2D.prototype.fillText;
CanvasRenderingContext2D.prototype.fillText = function (text, x, y, ...rest) {
  if (this.canvas.closest && this.canvas.closest('.uplot'))
    window.__canvasText.push([String(text), this.textAlign]);
  return fillText.call(this, text, x, y, ...rest);
};
"""
_PLOT_BOX = """() => {
  const r = document.querySelector('.uplot').getBoundingClientRect();
  return [r.left, r.top, r.right, r.bottom];
}"""


def test_shipped_face_model_page_without_a_checkpoint(tmp_path):
    """``python src/explore.py`` alone: the shipped ICT face model, at 1400×900 with the plot
    in view, an eigenvalue-index x axis and the colour scale fitted to the first decode."""
    if find_chromium() is None:
        pytest.skip(CHROMIUM_HINT)
    with _explorer_server([], tmp_path) as server:
        assert "the shipped model 'ict_face'" in server.log_path.read_text()
        with headless_page(server.url, 1400, 900, init_script=_RECORD_CANVAS_TEXT) as page:
            page.wait_for_selector(".uplot canvas")
            page.wait_for_function("() => window.__canvasText.length > 0")
            drawn = page.evaluate("() => window.__canvasText")
            x_ticks = {t for t, align in drawn if align == "center" and t != "index i"}
            assert x_ticks and all(re.fullmatch(r"\d+", t) for t in x_ticks), drawn
            left, top, right, bottom = page.evaluate(_PLOT_BOX)
            assert 0 <= left < right <= 1400 and 0 <= top < bottom <= 900, (
                left,
                top,
                right,
                bottom,
            )
            page.mouse.move((left + right) / 2, (top + bottom) / 2)
            page.wait_for_function(f"() => ({_LEGEND_X})() && ({_LEGEND_X})() !== '--'")
            readout = page.evaluate(_LEGEND_X)
            assert re.fullmatch(r"\d+", readout), f"x readout {readout!r} is not an index"
            assert 1 <= int(readout) <= 30
            status = re.search(
                r"displacement max ([\d.e+-]+), mean [\d.e+-]+ \(colour 0 → ([\d.e+-]+)\)",
                page.inner_text("body"),
            )
            assert status and status.group(1) == status.group(2), status


def test_make_exact_refines_with_the_fem_spectrum_and_cancels(session):
    """ "make it exact": the refined mesh's spectrum, recomputed independently, is what the
    session reports, is closer to μ than the preview's, and a callback's False cancels."""
    from spec2shape.apps.editing import check_edit

    with pytest.raises(ValueError, match="no edit yet"):
        session.make_exact()
    session.edit.low_pass = 0.8
    preview = session.decode()
    opts = {"fem_order": 1, "latent_steps": 10, "vertex_steps": 20}
    calls = []
    out = session.make_exact(callback=lambda d, t, m: calls.append((d, t)), **opts)
    assert not out.cancelled and out.steps == 30 and calls[-1] == (30, 30)
    settings = session.settings
    spectrum = lambda v: mesh_spectrum(  # noqa: E731
        v, session.faces, k=K, order=settings.order, normalize=settings.normalize
    )
    np.testing.assert_allclose(out.fem, spectrum(out.decoded.vertices), rtol=1e-6)
    with torch.no_grad():
        base = session.model.shape_from_spectrum(torch.tensor(session.current.evals[None]).float())
    np.testing.assert_allclose(out.fem_unedited, spectrum(base[0].double().numpy()), rtol=1e-6)
    (check,) = out.checks
    (want,) = check_edit(out.fem, out.fem_unedited, [low_pass(K, gain=0.8)])
    assert check.verdict == want.verdict
    mu = preview.mu
    target = out.fem_unedited * mu / session.current.evals  # the "relative" target
    before = np.abs(spectrum(preview.vertices) / target - 1).mean()
    assert np.abs(out.fem / target - 1).mean() < before
    stopped = session.make_exact(callback=lambda d, t, m: d < 3, **opts)
    assert stopped.cancelled and stopped.steps == 3
    session.edit.other, session.edit.t = list(session.shapes)[1], 0.5
    with pytest.raises(ValueError, match="interpolation"):
        session.make_exact(**opts)


def test_app_make_exact_shows_the_result_until_the_next_edit(session, tmp_path):
    opts = {"fem_order": 1, "latent_steps": 5, "vertex_steps": 10}
    app = ExplorerApp(session, port=_free_port(), save_dir=tmp_path, exact=opts)
    try:
        assert np.isnan(app.plot.data[4]).all()  # no exact result yet
        app.low.value = 0.8
        app.start_exact().join(timeout=120)
        exact = app.exact_result
        assert exact is not None and app.last_decoded is exact.decoded
        np.testing.assert_allclose(app.plot.data[4], exact.fem)
        assert "**exact** (15 steps" in app.status.content
        app.low.value = 0.85  # an edit drops the result: the preview again
        assert app.exact_result is None and np.isnan(app.plot.data[4]).all()
        np.testing.assert_allclose(app.last_decoded.vertices, session.decode().vertices)
        app.exact_options = {"fem_order": 1, "latent_steps": 5, "vertex_steps": 100000}
        thread = app.start_exact()
        with pytest.raises(ValueError, match="already running"):
            app.start_exact()
        deadline = time.monotonic() + 60
        while "step" not in app.exact_status.content and time.monotonic() < deadline:
            time.sleep(0.05)
        app.cancel_exact()
        thread.join(timeout=60)
        assert not thread.is_alive() and app.exact_result is None
        assert "cancelled after" in app.exact_status.content
    finally:
        app.stop()


@pytest.mark.slow
def test_make_exact_in_headless_chromium(run_dir, tmp_path):
    """The page's "make it exact": request, progress, result (the FEM checks; the plot's FEM
    series is checked on the server, test_app_make_exact_…), then a request cancelled from
    the page."""
    if find_chromium() is None:
        pytest.skip(CHROMIUM_HINT)
    ckpt = run_dir / "checkpoints" / "last.ckpt"
    args = [
        f"ckpt_path={ckpt}",
        "explore.exact.fem_order=1",
        "explore.exact.latent_steps=5",
        "explore.exact.vertex_steps=300",
    ]  # fmt: skip  (≈ 6 s on the tiny run)
    with _explorer_server(args, tmp_path) as server:
        with headless_page(server.url, 1200, 800) as page:
            n = status_update(page)
            slider(page, "low-pass gain").press("Home")  # λ1..λ8 × 0.5
            page.get_by_text(f"update {n + 1}").first.wait_for()
            page.get_by_role("button", name="make it exact").click()
            page.get_by_text(re.compile(r"exact step \d+ / 305")).first.wait_for()  # progress
            page.get_by_text(re.compile(r"exact \(305 steps")).first.wait_for()  # the result
            body = page.inner_text("body")
            assert re.search(r"λ1\.\.λ8 × 0\.5: realised × [\d.]+ by the FEM spectrum", body), body
            page.get_by_role("button", name="make it exact").click()
            page.get_by_text(re.compile(r"exact step \d+ / 305")).first.wait_for()
            page.get_by_role("button", name="cancel exact").click()
            page.get_by_text(re.compile(r"cancelled after \d+ steps")).first.wait_for()
    log = server.log_path.read_text()
    assert server.exit_code == 0 and "explorer stopped" in log, log
