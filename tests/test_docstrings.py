"""Module docstrings hold the maths, the contract and the choices in about a screen; timing
tables and measurement logs live in docs/benchmarks.md (issue 14)."""

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "spec2shape"
MODULES = sorted(p for p in PACKAGE.rglob("*.py") if "datasets" not in p.relative_to(PACKAGE).parts)
# Seconds, milliseconds or speed-ups as a measurement reports them ("1.42 s", "2.3 ms", "7.9x").
TIMING = re.compile(r"\b\d+(\.\d+)? ?(s|ms)\b(?! *[=<>])|\b\d+(\.\d+)?[×x]\b")
MAX_LINES = 45


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_module_docstring_is_a_screen_without_measurement_logs(path):
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    assert doc.count("\n") + 1 <= MAX_LINES, f"{path.name}: {doc.count(chr(10)) + 1} lines"
    timings = [m.group(0) for m in TIMING.finditer(doc)]
    assert len(timings) <= 2, f"{path.name}: measurements {timings[:5]} belong in benchmarks.md"


def test_benchmarks_hold_the_moved_eigensolver_log():
    text = (PACKAGE.parents[1] / "docs" / "benchmarks.md").read_text()
    assert "## Eigensolver design measurements" in text
    eigs = " ".join((PACKAGE / "spectral" / "eigs.py").read_text().split())
    assert '``docs/benchmarks.md`` ("Eigensolver design measurements")' in eigs
