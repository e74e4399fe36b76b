"""The import layering of pyproject.toml ([tool.importlinter]) holds: ``lint-imports`` passes.

So the README's test command checks the layers too (CI also runs it in .ci/run).
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _lint_imports() -> str | None:
    here = Path(sys.executable).with_name("lint-imports")
    return str(here) if here.is_file() else shutil.which("lint-imports")


def test_import_layers_contract_is_kept():
    exe = _lint_imports()
    if exe is None:
        pytest.skip("import-linter is not installed (pip install -e '.[test]')")
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]),
    }
    proc = subprocess.run([exe], cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "broken" in proc.stdout and " 0 broken" in proc.stdout


# -- The scripts outside the package: src/*.py, data_prep/*.py, benchmarks/*.py --------------
# import-linter checks packages; these are scripts, so their part of the contract is checked
# here from their import statements (every `import` / `from … import`, at any depth).
DRIVERS = (  # the top layer: what an entry script may call (one of them)
    "spec2shape.training",
    "spec2shape.evaluate",
    "spec2shape.apps",
    "spec2shape.explorer",
    "spec2shape.evaluation.report",
    "spec2shape.evaluation.shift",
)
PLUMBING = ("spec2shape.cli", "spec2shape.config", "spec2shape.errors")
# data_prep builds dataset files: nothing above the sources layer (no model, run or app code).
PREP_ALLOWED = (*PLUMBING, "spec2shape.sources", "spec2shape.data")


def _imports(path: Path) -> list[tuple[str, list[str]]]:
    """``(module, imported names)`` of every import statement of ``path``."""
    import ast

    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.module, [alias.name for alias in node.names]))
    return found


def _under(module: str, prefixes) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def _project(path: Path) -> list[str]:
    return [m for m, _ in _imports(path) if _under(m, ("spec2shape",))]


@pytest.mark.parametrize("script", sorted((ROOT / "src").glob("*.py")), ids=lambda p: p.name)
def test_entry_scripts_are_thin(script):
    """An entry script imports the plumbing and one driver of the top layer, nothing else."""
    modules = _project(script)
    assert modules, f"{script.name} imports nothing of spec2shape"
    others = {m for m in modules if not _under(m, PLUMBING)}
    assert all(_under(m, DRIVERS) for m in others), f"{script.name} imports {sorted(others)}"
    drivers = {d for d in DRIVERS if any(_under(m, (d,)) for m in others)}
    assert len(drivers) <= 1, f"{script.name} calls several drivers: {sorted(others)}"


@pytest.mark.parametrize("script", sorted((ROOT / "data_prep").glob("*.py")), ids=lambda p: p.name)
def test_data_prep_scripts_stay_below_the_models(script):
    bad = [m for m in _project(script) if not _under(m, PREP_ALLOWED)]
    assert not bad, f"data_prep/{script.name} imports {bad} (only {PREP_ALLOWED})"


@pytest.mark.parametrize("script", sorted((ROOT / "benchmarks").glob("*.py")), ids=lambda p: p.name)
def test_benchmarks_use_public_names_only(script):
    """Benchmarks measure the public API: no private name, no test helper."""
    for module, names in _imports(script):
        assert not module.startswith(("tests", "helpers")), f"{script.name} imports {module}"
        if _under(module, ("spec2shape",)):
            private = [n for n in names if n.startswith("_")]
            assert not private, f"{script.name} imports private {private} from {module}"


def test_the_package_imports_no_script():
    """Nothing in src/spec2shape imports data_prep, benchmarks or an entry script."""
    scripts = {p.stem for p in (ROOT / "src").glob("*.py")} | {"data_prep", "benchmarks"}
    for path in (ROOT / "src" / "spec2shape").rglob("*.py"):
        bad = [m for m, _ in _imports(path) if m.split(".")[0] in scripts]
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"
