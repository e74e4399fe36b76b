"""compute_spectra's worker processes never outlive their parent (issue 14).

A real ``compute_spectra`` run with 2 workers, whose per-shape spectrum is substituted by a
60 s sleep, is started in a subprocess; the test kills (SIGKILL) or terminates (SIGTERM) the
parent and checks through /proc that the workers are gone within a few seconds (before, they
lived on until their task ended).
"""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from spec2shape.data.pool import WorkerPool

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")

RUN = textwrap.dedent(
    """
    import sys, time
    import numpy as np, trimesh
    import spec2shape.data.spectra as spectra
    from spec2shape.data import compute_spectra, write_dataset

    def slow(vertices, faces, k, order, normalize, boundary="neumann"):
        time.sleep(60)
        return np.arange(1.0, k + 1)

    spectra._spectrum = slow
    m = trimesh.creation.icosphere(subdivisions=0)
    write_dataset(sys.argv[1], vertices=np.stack([m.vertices] * 4), faces=m.faces, K=3)
    compute_spectra(sys.argv[1], workers=2, progress=False)
    """
)


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")  # a zombie has exited (only its entry is left)


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except (FileNotFoundError, ProcessLookupError):
                continue
            if int(fields[1]) == pid and fields[0] not in ("Z", "X"):
                out.append(int(entry.name))
    return out


def _wait(condition, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.1)
    return condition()


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_workers_exit_when_the_parent_is_killed(tmp_path, sig):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    parent = subprocess.Popen([sys.executable, "-c", RUN, str(tmp_path / "d.h5")], env=env)
    workers = []
    try:
        assert _wait(lambda: len(_children(parent.pid)) >= 2, 120), "workers never started"
        workers = _children(parent.pid)
        time.sleep(0.5)  # let the workers pick up their (60 s) tasks
        parent.send_signal(sig)
        assert parent.wait(timeout=10) == -sig
        assert _wait(lambda: not any(_alive(w) for w in workers), 5), (
            f"workers {[w for w in workers if _alive(w)]} outlived their parent"
        )
    finally:
        if parent.poll() is None:
            parent.kill()
        for w in set(workers) | set(_children(parent.pid)):
            if _alive(w):  # only on failure: leave no stray processes behind
                os.kill(w, signal.SIGKILL)


def test_an_exception_in_the_parent_stops_the_workers_at_once():
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt), WorkerPool(2) as pool:
        pool.submit(time.sleep, 60)
        pool.submit(time.sleep, 60)
        time.sleep(0.5)
        workers = [p.pid for p in pool._processes.values()]
        raise KeyboardInterrupt
    assert time.monotonic() - t0 < 10
    assert not any(_alive(w) for w in workers)
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # handler restored
