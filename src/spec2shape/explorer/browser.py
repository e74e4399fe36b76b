"""Drive the explorer page in a headless Chromium (tests, screenshots, latency benchmark).

The browser is the system's Chromium (Debian's ``chromium`` package, installed by
``./setup.sh test`` when missing and run as root with apt-get), driven by Playwright for
Python — never a browser that Playwright downloads. It runs without a display or GPU:
WebGL falls back to SwiftShader (software rendering; ``--enable-unsafe-swiftshader``
allows it in Chromium ≥ 139), every network feature that would reach outside is off, and
each session uses a fresh profile directory.
"""

from __future__ import annotations

import contextlib
import re
import shutil
import tempfile
from collections.abc import Iterator

from spec2shape.errors import MissingFileError

__all__ = [
    "CHROMIUM_HINT",
    "CHROMIUM_FLAGS",
    "find_chromium",
    "headless_page",
    "screenshot",
    "slider",
    "status_update",
]

CHROMIUM_FLAGS = (
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


# What a browser test's skip (and headless_page's error) says: the one command that enables it.
CHROMIUM_HINT = (
    "Debian's chromium is not on PATH; enable the browser tests with: sudo apt-get install -y "
    "chromium (./setup.sh test does it when run as root)"
)


def find_chromium() -> str | None:
    """Path of the system Chromium (``chromium``/``chromium-browser`` on PATH), or None."""
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


@contextlib.contextmanager
def headless_page(
    url: str,
    width: int = 1400,
    height: int = 900,
    timeout_s: float = 300.0,
    init_script: str | None = None,
) -> Iterator:
    """A Playwright page of the system Chromium showing ``url`` once its status is up.

    ``timeout_s`` bounds every page operation (software WebGL on a loaded 2-core machine
    takes tens of seconds for the first frame); ``init_script`` is JavaScript run before the
    page's own (e.g. to record what is drawn on canvases).

    Raises
    ------
    FileNotFoundError
        Chromium is not installed (``apt-get install -y chromium``).
    """
    from playwright.sync_api import sync_playwright

    executable = find_chromium()
    if executable is None:
        raise MissingFileError(f"{CHROMIUM_HINT}.")
    with tempfile.TemporaryDirectory(prefix="spec2shape-chromium-") as profile:
        with sync_playwright() as pw:
            context = pw.chromium.launch_persistent_context(
                profile,
                executable_path=executable,
                headless=True,
                args=list(CHROMIUM_FLAGS),
                viewport={"width": width, "height": height},
            )
            try:
                page = context.pages[0] if context.pages else context.new_page()
                page.set_default_timeout(1e3 * timeout_s)
                if init_script:
                    page.add_init_script(init_script)
                page.goto(url)
                page.get_by_text(re.compile(r"update \d+")).first.wait_for()
                yield page
            finally:
                context.close()


def slider(page, label: str):
    """The thumb (``role=slider``, keyboard-operable) of the viser slider labelled ``label``."""
    target = page.locator("label", has_text=label).first.get_attribute("for")
    return page.locator(f"[id='{target}'] [role=slider]")


def status_update(page) -> int:
    """The update counter of the explorer's status line (``update <n>``)."""
    match = re.search(r"update (\d+)", page.inner_text("body"))
    if match is None:
        raise RuntimeError("the explorer's status line is not on the page")
    return int(match.group(1))


def screenshot(
    url: str,
    path: str,
    low_pass: float = 1.0,
    width: int = 1400,
    height: int = 900,
    exact: bool = False,
):
    """Save a screenshot of the explorer at ``url`` after setting the low-pass gain (slider
    steps of 0.01 through the keyboard, as a user would) and letting the page settle; with
    ``exact``, after pressing "make it exact" and waiting for its result."""
    import time

    with headless_page(url, width, height) as page:
        for close in page.locator("button.mantine-Notification-closeButton").all():
            close.click()  # the "software WebGL" notice
        steps = round((1.0 - low_pass) / 0.01)
        n = status_update(page)
        thumb = slider(page, "low-pass gain")
        for _ in range(abs(steps)):
            thumb.press("ArrowLeft" if steps > 0 else "ArrowRight")
        if steps:
            page.get_by_text(f"update {n + abs(steps)}").first.wait_for()
        if exact:
            page.get_by_role("button", name="make it exact").click()
            page.get_by_text(re.compile(r"exact \(\d+ steps")).first.wait_for()
            # The click scrolled the control panel down to the button: back to its top.
            page.evaluate("() => document.querySelectorAll('*').forEach(e => { e.scrollTop = 0; })")
        time.sleep(5.0)
        page.screenshot(path=path)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="Screenshot of a running explorer page.")
    parser.add_argument("url")
    parser.add_argument("out", help="PNG path")
    parser.add_argument("--low-pass", type=float, default=1.0, help="low-pass gain to set")
    parser.add_argument("--exact", action="store_true", help='then press "make it exact"')
    args = parser.parse_args()
    screenshot(args.url, args.out, args.low_pass, exact=args.exact)
