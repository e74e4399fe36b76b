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


# A reference to a section of docs/benchmarks.md: ``docs/benchmarks.md`` ("Title") or , "Title".
SECTION_REF = re.compile(r"docs/benchmarks\.md`*,? *\(?\"([^\"]+)\"")


def test_benchmark_references_name_existing_sections():
    """Every docstring that sends the reader to a section of docs/benchmarks.md names one that
    exists (measurement logs moved out of the code must stay findable)."""
    text = (PACKAGE.parents[1] / "docs" / "benchmarks.md").read_text()
    headings = [line[3:].strip() for line in text.splitlines() if line.startswith("## ")]
    refs = {}
    for path in MODULES:
        source = " ".join(path.read_text().split())
        for match in SECTION_REF.finditer(source):
            refs.setdefault(match.group(1), path.relative_to(PACKAGE))
    assert refs, "no module references a docs/benchmarks.md section (is the pattern stale?)"
    missing = {
        title: str(path)
        for title, path in refs.items()
        if not any(h.startswith(title) for h in headings)
    }
    assert not missing, f"sections not in docs/benchmarks.md: {missing}"
