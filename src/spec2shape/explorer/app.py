"""The explorer's web page: an :class:`ExplorerSession` on a viser server.

viser serves its browser client from the wheel (no CDN, works offline) and keeps every
control on the server: a slider move arrives as a callback, :meth:`ExplorerApp.refresh`
decodes D(π(μ)) (one forward pass) and pushes the new mesh, its per-vertex displacement
colours, the eigenvalue plot and a status line to every connected page. Updates are
serialised by a lock (viser runs callbacks in a thread pool).

The page. *Input*: a shape of the run's dataset split, a file path on the server or an
uploaded file. *Bands*: the paper's low-pass (λ1..λ12) and band-pass (λ(k−11)..λk) gains
(Fig. 8) and a free band (index range and gain). *Per eigenvalue*: one gain each.
*Interpolation*: towards a second shape, in latent or eigenvalue space. *Actions*: reset,
save (PLY + μ as ``.npy`` into ``save_dir``) and any extra actions passed in ``actions``
(name → ``fn(session)``; e.g. the applications' style transfer), each a button. For mesh
models, "make it exact" refines the current edit with the exact FEM spectrum in the loop
(:meth:`ExplorerSession.make_exact`, seconds rather than milliseconds) in a background
thread, with a progress bar and a "cancel exact" button; the result replaces the preview
until the next edit, its FEM spectrum is drawn beside μ ("FEM exact") and the status says,
per band, whether the FEM spectrum honours the edit. Any edit, input change or reset
cancels a running refinement and returns to the fast D(π(μ)) preview. The scene
shows the input (grey, left) and D(π(μ)) (right) coloured by displacement from the input
(viridis). The top of the colour map is fitted to the first decoded shape of each input (its
largest displacement, so the first view is neither saturated nor flat), unless
``color_scale`` fixes it as a fraction of the input's bounding-box diagonal; the "colour
max" slider moves it afterwards. The plot, at the top of the panel so it is visible at
1400×900, shows λ, μ and ρ(E(D(π(μ)))) against the eigenvalue index. On the synthetic tubes
a note says what the spectrum cannot tell (:data:`SYNTHETIC_NOTE`).

Errors in a callback (a missing file, a mesh of the wrong kind) are logged and shown on the
page as a notification; the server keeps running.
"""

from __future__ import annotations

import contextlib
import logging
import re
import tempfile
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import trimesh
import viser
from matplotlib import colormaps

from spec2shape.config import check_int
from spec2shape.errors import InputError
from spec2shape.explorer.session import SPACES, Decoded, ExactEdit, ExplorerSession, as_3d

log = logging.getLogger(__name__)

__all__ = ["ExplorerApp", "SYNTHETIC_NOTE", "displacement_colors"]

NONE = "(none)"
# Camera direction per up axis, in units of the input's largest extent.
_CAMERA = {"+y": (0.0, 0.3, 1.6), "+z": (0.0, -1.6, 0.3)}
# Shown when the run's dataset is the synthetic tubes (``spec2shape.sources.synthetic``).
SYNTHETIC_NOTE = (
    "**What the spectrum can tell.** Isometric shapes share their Laplace–Beltrami spectrum. "
    "The default tubes vary only intrinsically (length, radius, cross-section, profile, a "
    "bump) and leave out their isometric twins (the section turned by 90°, the mirror "
    "image), so λ determines them. Bent tubes (`data=synthetic_articulated`) differ: bending "
    "is nearly isometric, so λ fixes their style but hardly their pose, and a bent test tube "
    "may decode straight."
)
_SYNTHETIC_GENERATORS = ("spec2shape.sources.synthetic.prepare_synthetic",)


def displacement_colors(displacement: np.ndarray, vmax: float) -> np.ndarray:
    """(n, 3) uint8 viridis colours of ``displacement / vmax`` clipped to [0, 1]."""
    t = np.clip(np.asarray(displacement, np.float64) / max(vmax, 1e-30), 0.0, 1.0)
    return (colormaps["viridis"](t)[:, :3] * 255).round().astype(np.uint8)


class ExplorerApp:
    """The explorer page for ``session``, served at ``http://host:port``.

    Parameters
    ----------
    session : ExplorerSession
    host, port :
        Where to listen; ``127.0.0.1`` (this machine only) by default. viser moves to the
        next free port when ``port`` is taken: :attr:`url` is the one in use.
    save_dir : path-like
        Where "save" writes ``<shape>_<n>.ply`` and ``<shape>_<n>_mu.npy``.
    gain_range : (float, float)
        Range of every gain slider.
    color_scale : float, optional
        Displacement shown at the top of the colour map, as a fraction of the input's
        bounding-box diagonal; None (default): the first decoded shape's largest
        displacement, refitted whenever another input is selected.
    up : {"+y", "+z"}
        The shapes' up axis (camera placement).
    environment_map : bool
        Image-based lighting (nicer, but costly where WebGL runs in software); the default
        lights never cast shadows (a second render pass).
    actions : mapping of str to callable, optional
        Extra buttons in *Actions*: ``fn(session)`` may edit ``session.edit`` or add and
        select inputs (``session.add_shape``); the page is refreshed afterwards.
    exact : mapping, optional
        Keywords of :meth:`ExplorerSession.make_exact` for "make it exact" (``fem_order``,
        ``latent_steps``, ``vertex_steps``, …); default its own.
    """

    def __init__(
        self,
        session: ExplorerSession,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        save_dir: str | Path = ".",
        gain_range: tuple[float, float] = (0.5, 1.5),
        color_scale: float | None = None,
        up: str = "+y",
        environment_map: bool = True,
        actions: Mapping[str, Callable[[ExplorerSession], None]] | None = None,
        exact: Mapping | None = None,
    ):
        if up not in _CAMERA:
            raise InputError(f"explore.up must be one of {sorted(_CAMERA)}, got {up!r}.")
        self.session = session
        self.save_dir = Path(save_dir)
        self.gain_range = tuple(float(g) for g in gain_range)
        self.fit_colors = color_scale is None
        self.color_scale = 0.05 if color_scale is None else float(color_scale)
        self._fit_pending = self.fit_colors
        self.note = SYNTHETIC_NOTE if session.source in _SYNTHETIC_GENERATORS else ""
        self.up = up
        self.actions = dict(actions or {})
        self.exact_options = dict(exact or {})
        self.exact_result: ExactEdit | None = None  # shown instead of the preview while set
        self._exact_thread: threading.Thread | None = None
        self._exact_cancel = threading.Event()
        self._generation = 0  # bumped by every edit / input change: stale results are dropped
        self.updates = 0  # decodes pushed to the page
        self.last_decoded: Decoded | None = None
        self.last_ms = float("nan")
        self._lock = threading.RLock()
        self._quiet = False  # set while controls are reset programmatically
        self._mesh = None
        port = check_int(port, "explore.port", minimum=1, maximum=65535, fix="e.g. 8080.")
        self._upload_dir = tempfile.TemporaryDirectory(prefix="spec2shape-explorer-")
        try:
            self.server = viser.ViserServer(host=host, port=port, verbose=False)
        except BaseException:
            self._upload_dir.cleanup()
            raise
        try:
            self.server.gui.configure_theme(control_width="large")
            self.server.scene.set_up_direction(up)
            self.server.scene.configure_default_lights(cast_shadow=False)
            if not environment_map:
                self.server.scene.configure_environment_map(hdri=None)
            self._build_gui()
            self._show_input()
            self.refresh()
        except BaseException:
            self.stop()  # a half-built page must not keep the server thread (and process) alive
            raise

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    def stop(self) -> None:
        """Stop the server (and a running "make it exact") and remove uploaded files."""
        self._exact_cancel.set()
        self.server.stop()
        self._upload_dir.cleanup()

    # -- GUI ---------------------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui, s, k = self.server.gui, self.session, self.session.k
        lo, hi = self.gain_range
        names = list(s.shapes)

        def gain(label: str, hint: str | None = None):
            return gui.add_slider(label, lo, hi, step=0.01, initial_value=1.0, hint=hint)

        self.status = gui.add_markdown("")
        self.exact_status = gui.add_markdown("")  # progress and outcome of "make it exact"
        x = np.arange(1, k + 1, dtype=np.float64)
        self.plot = gui.add_uplot(
            (x, s.current.evals, s.current.evals, s.current.evals, np.full(k, np.nan)),
            (
                viser.uplot.Series(label="i"),
                viser.uplot.Series(label="λ input", stroke="gray", width=2),
                viser.uplot.Series(label="μ edited", stroke="#1f77b4", width=2),
                viser.uplot.Series(label="ρ(decoded)", stroke="#d62728", width=1, dash=[4, 4]),
                viser.uplot.Series(label="FEM exact", stroke="#2ca02c", width=2),
            ),
            title="eigenvalues λi",
            # x is the eigenvalue index: not uPlot's default time axis, integer ticks only.
            scales={"x": {"time": False}},
            axes=({"label": "index i", "incrs": (1, 2, 5, 10, 20, 50, 100)}, {}),
            aspect=1.6,
        )
        if self.note:
            gui.add_markdown(self.note)
        with gui.add_folder("Input"):
            self.shape = gui.add_dropdown("shape", names, initial_value=s.current.name)
            self.file = gui.add_text("file", "", hint="path of a mesh / point cloud on the server")
            self.load = gui.add_button("load file")
            self.upload = gui.add_upload_button("upload file", hint="mesh or point-cloud file")
        with gui.add_folder("Bands (Fig. 8)"):
            n_lo, n_hi = min(12, k), max(1, k - 11)
            self.low = gain("low-pass gain", f"multiplies λ1..λ{n_lo}")
            self.high = gain("band-pass gain", f"multiplies λ{n_hi}..λ{k}")
            self.start = gui.add_slider("band start", 1, k, step=1, initial_value=1)
            self.stop_ = gui.add_slider("band stop", 1, k, step=1, initial_value=k)
            self.band_gain = gain("band gain", "multiplies λ(start)..λ(stop)")
        with gui.add_folder("Per eigenvalue", expand_by_default=False):
            self.gains = [gain(f"λ{i + 1} gain") for i in range(k)]
        with gui.add_folder("Interpolation"):
            self.other = gui.add_dropdown("to shape", [NONE, *names], initial_value=NONE)
            self.space = gui.add_dropdown("space", SPACES, initial_value="latent")
            self.t = gui.add_slider("t", 0.0, 1.0, step=0.01, initial_value=0.0)
        with gui.add_folder("Actions"):
            self.reset_button = gui.add_button("reset")
            self.save_button = gui.add_button("save")
            # Further applications (e.g. style transfer) register here as buttons.
            self.action_buttons = {name: gui.add_button(name) for name in self.actions}
            self.exact_button = self.cancel_button = self.progress = None
            if s.faces is not None:
                self.exact_button = gui.add_button(
                    "make it exact", hint="refine the decode so that its own FEM spectrum is μ"
                )
                self.cancel_button = gui.add_button("cancel exact", disabled=True)
                self.progress = gui.add_progress_bar(0.0, visible=False)
        with gui.add_folder("View"):
            self.color = gui.add_slider(
                "colour max",
                0.005,
                0.5,
                step=0.005,
                initial_value=min(self.color_scale, 0.5),
                hint="displacement at the top of the colour map / input bbox diagonal",
            )

        edits = [self.low, self.high, self.start, self.stop_, self.band_gain, *self.gains]
        for control in [*edits, self.space, self.t, self.other]:
            control.on_update(self._guard(self._on_edit))
        self.shape.on_update(self._guard(self._on_shape))
        self.color.on_update(self._guard(self._on_color))
        self.load.on_click(self._guard(lambda _e: self._load(self.file.value)))
        self.upload.on_upload(self._guard(self._on_upload))
        self.reset_button.on_click(self._guard(lambda _e: self.reset()))
        self.save_button.on_click(self._guard(self._on_save))
        for name, button in self.action_buttons.items():
            button.on_click(self._guard(lambda _e, fn=self.actions[name]: self._run_action(fn)))
        if self.exact_button is not None:
            self.exact_button.on_click(self._guard(lambda _e: self.start_exact()))
            self.cancel_button.on_click(self._guard(lambda _e: self.cancel_exact()))

    def _guard(self, callback):
        """Run ``callback(event)``; log an error and show it on the page instead of raising."""

        def wrapped(event):
            if self._quiet:
                return
            try:
                callback(event)
            except Exception as err:  # a GUI callback must not kill the server
                log.warning("explorer: %s: %s", type(err).__name__, err)
                if event.client is not None:
                    event.client.add_notification(
                        type(err).__name__, str(err), color="red", auto_close_seconds=15.0
                    )

        return wrapped

    # -- callbacks ---------------------------------------------------------------------------
    def _on_edit(self, _event) -> None:
        start, stop = sorted((int(self.start.value), int(self.stop_.value)))
        e = self.session.edit
        e.low_pass, e.band_pass = float(self.low.value), float(self.high.value)
        e.band = (start, stop, float(self.band_gain.value))
        e.gains = np.array([float(g.value) for g in self.gains])
        e.other = None if self.other.value == NONE else self.other.value
        e.space, e.t = self.space.value, float(self.t.value)
        self._drop_exact()
        self.refresh()

    def _on_color(self, _event) -> None:
        self.color_scale = float(self.color.value)
        self.refresh()

    def _on_shape(self, _event) -> None:
        self._drop_exact()
        self.session.select(self.shape.value)
        self._show_input()
        self.refresh()

    def _load(self, path: str, name: str | None = None) -> None:
        if not path.strip():
            raise InputError("type the path of a mesh or point-cloud file on the server first.")
        self.session.load_file(path.strip(), name=name)
        self._sync_inputs()

    def _on_upload(self, _event) -> None:
        upload = self.upload.value
        path = Path(self._upload_dir.name) / Path(upload.name).name
        path.write_bytes(upload.content)
        self._load(str(path), name=f"upload {upload.name}")

    def _run_action(self, fn: Callable[[ExplorerSession], None]) -> None:
        self._drop_exact()
        with self._lock:
            fn(self.session)
        self._sync_inputs()

    def _on_save(self, event) -> None:
        stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", self.session.current.name)
        paths = self.session.save(self.last_decoded, self.save_dir, f"{stem}_{self.updates:04d}")
        if event.client is not None:
            event.client.add_notification(
                "saved", ", ".join(str(p) for p in paths), auto_close_seconds=10.0
            )

    def _sync_inputs(self) -> None:
        """Show the session's inputs in the dropdowns and its current input on the page."""
        names = list(self.session.shapes)
        self._drop_exact()
        with self._controls_quiet():
            self.shape.options = names
            self.other.options = [NONE, *names]
            self.shape.value = self.session.current.name
        self._show_input()
        self.refresh()

    def reset(self) -> None:
        """Every control back to its initial value, the edit undone, one refresh."""
        with self._controls_quiet():
            for control in [self.low, self.high, self.band_gain, *self.gains]:
                control.value = 1.0
            self.start.value, self.stop_.value = 1, self.session.k
            self.other.value, self.space.value, self.t.value = NONE, "latent", 0.0
        self._drop_exact()
        self.session.reset()
        self.refresh()

    # -- make it exact -----------------------------------------------------------------------
    @property
    def exact_running(self) -> bool:
        return self._exact_thread is not None and self._exact_thread.is_alive()

    def start_exact(self) -> threading.Thread:
        """Start "make it exact" on the current edit in a background thread (module
        docstring); returns the thread. Refused while one runs or for point-cloud models."""
        if self.exact_button is None:
            raise InputError("make it exact needs a mesh model (the FEM spectrum of the mesh).")
        with self._lock:
            if self.exact_running:
                raise InputError("make it exact is already running; wait or press cancel exact.")
            self.exact_result = None
            self._exact_cancel = cancel = threading.Event()
            generation = self._generation
            self.exact_button.disabled, self.cancel_button.disabled = True, False
            self.progress.value, self.progress.visible = 0.0, True
            self._exact_thread = threading.Thread(
                target=self._exact_worker, args=(cancel, generation), daemon=True,
                name="explorer-exact",
            )  # fmt: skip
            self._exact_thread.start()
            return self._exact_thread

    def cancel_exact(self) -> None:
        """Stop a running "make it exact"; the fast preview stays on the page."""
        self._exact_cancel.set()

    def _drop_exact(self) -> None:
        """The edit changed: cancel a running refinement, forget a shown result."""
        self._generation += 1
        self._exact_cancel.set()
        self.exact_result = None

    def _exact_worker(self, cancel: threading.Event, generation: int) -> None:
        progress, status = self.progress, self.exact_status

        def report(done: int, total: int, misfit: float):
            progress.value = 100.0 * done / max(total, 1)
            status.content = f"**exact** step {done} / {total}, misfit {misfit:.3g}"
            return not cancel.is_set()

        status.content = "**exact** starting (FEM spectrum in the loop)"
        try:
            result = self.session.make_exact(callback=report, **self.exact_options)
        except Exception as err:  # shown on the page; the server keeps running
            log.warning("explorer: make it exact: %s: %s", type(err).__name__, err)
            status.content = f"**exact** failed: {err}"
            self._notify(type(err).__name__, str(err), color="red")
            result = None
        finally:
            self.exact_button.disabled, self.cancel_button.disabled = False, True
            progress.visible = False
        if result is None:
            return
        if result.cancelled or cancel.is_set():
            status.content = (
                f"**exact** cancelled after {result.steps} steps; the preview D(π(μ)) stays"
            )
            return
        with self._lock:
            if generation != self._generation:
                return  # the edit moved on while it ran
            self.exact_result = result
            status.content = ""
            self.refresh()

    def _notify(self, title: str, body: str, color: str | None = None) -> None:
        for client in self.server.get_clients().values():
            client.add_notification(title, body, color=color, auto_close_seconds=15.0)

    @contextlib.contextmanager
    def _controls_quiet(self):
        """Set controls from Python without each one triggering a refresh."""
        self._quiet = True
        try:
            yield
        finally:
            self._quiet = False

    # -- scene -------------------------------------------------------------------------------
    def _show_input(self) -> None:
        """Draw the current input (grey, left) and aim the camera at both shapes."""
        shape = self.session.current
        v = as_3d(shape.vertices)
        self._centre = v.mean(axis=0)
        v = v - self._centre
        extent = float(np.ptp(v, axis=0).max())
        self._diagonal = float(np.linalg.norm(np.ptp(v, axis=0)))
        self._offset = np.array([0.6 * extent, 0.0, 0.0])
        scene = self.server.scene
        if shape.faces is not None:
            scene.add_mesh_simple(
                "/input",
                v,
                shape.faces,
                color=(180, 180, 180),
                position=-self._offset,
                cast_shadow=False,
                receive_shadow=False,
            )
        else:
            scene.add_point_cloud(
                "/input", v, (150, 150, 150), point_size=0.01 * extent, position=-self._offset
            )
        if self._mesh is not None:
            self._mesh.position = self._offset
        self._fit_pending = self.fit_colors
        camera = self.server.initial_camera
        # Aim right of the pair so that both shapes sit left of the control panel.
        target = np.array([0.45 * extent, 0.0, 0.0])
        camera.look_at = tuple(target)
        camera.position = tuple(target + 1.25 * extent * np.asarray(_CAMERA[self.up]))
        for client in self.server.get_clients().values():
            client.camera.look_at = camera.look_at
            client.camera.position = camera.position

    def refresh(self) -> Decoded:
        """Decode the current edit and push mesh, colours, plot and status to the page."""
        with self._lock:
            start = time.perf_counter()
            exact = self.exact_result
            decoded = exact.decoded if exact is not None else self.session.decode()
            if self._fit_pending:
                self._fit_colour_scale(decoded.displacement)
            self._push(decoded)
            self.last_ms = 1e3 * (time.perf_counter() - start)
            self.last_decoded = decoded
            self.updates += 1
            d = decoded.displacement
            self.status.content = (
                f"**update {self.updates}** · {self.last_ms:.1f} ms · input "
                f"`{self.session.current.name}` · displacement max {d.max():.3g}, mean "
                f"{d.mean():.3g} (colour 0 → {self.color_max:.3g})"
            ) + self._edit_lines(decoded)
            log.debug("update %d decoded in %.1f ms", self.updates, self.last_ms)
            return decoded

    def _edit_lines(self, decoded: Decoded) -> str:
        """Status lines on the edit: the exact result's per-band FEM checks, or the bands ρ
        says the preview misses."""
        exact = self.exact_result
        if exact is not None:
            head = f"  \n**exact** ({exact.steps} steps, {exact.seconds:.1f} s, FEM in the loop)"
            return head + "".join(
                f"  \n{'✓' if c.verdict == 'honoured' else '⚠'} {c.describe()}"
                for c in exact.checks
            )
        unmet = [c for c in self.session.edit_checks(decoded) if c.verdict != "honoured"]
        return "".join(f"  \n**⚠ edit** {c.describe('ρ')}" for c in unmet)

    def _fit_colour_scale(self, displacement: np.ndarray) -> None:
        """Top of the colour map := the largest displacement (as a fraction of the diagonal)."""
        self._fit_pending = False
        top = float(np.max(displacement)) / max(self._diagonal, 1e-30)
        if top <= 0:
            return  # D(π(λ)) == the input: keep the scale
        self.color_scale = top
        with self._controls_quiet():
            self.color.max = max(float(self.color.max), top)
            self.color.value = top

    @property
    def color_max(self) -> float:
        """The displacement at the top of the colour map, in the shapes' length units."""
        return self.color_scale * self._diagonal

    def _push(self, decoded: Decoded) -> None:
        v = as_3d(decoded.vertices) - self._centre
        colors = displacement_colors(decoded.displacement, self.color_max)
        scene = self.server.scene
        if decoded.faces is not None:
            mesh = trimesh.Trimesh(v, decoded.faces, vertex_colors=colors, process=False)
            glb = mesh.export(file_type="glb", include_normals=True)
            if self._mesh is None:
                self._mesh = scene.add_glb(
                    "/decoded", glb, position=self._offset, cast_shadow=False, receive_shadow=False
                )
            else:
                self._mesh.glb_data = glb
        elif self._mesh is None:
            size = 0.01 * float(np.ptp(v, axis=0).max())
            self._mesh = scene.add_point_cloud(
                "/decoded", v, colors, point_size=size, position=self._offset
            )
        else:
            self._mesh.points, self._mesh.colors = v.astype(np.float16), colors
        rho = decoded.rho if decoded.rho is not None else np.full(self.session.k, np.nan)
        x = np.arange(1, self.session.k + 1, dtype=np.float64)
        exact = self.exact_result
        fem = exact.fem if exact is not None else np.full(self.session.k, np.nan)
        self.plot.data = (x, self.session.current.evals, decoded.mu, rho, fem)
