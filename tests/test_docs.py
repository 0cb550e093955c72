"""The documentation: the site builds strictly, its code runs, every export is documented.

Nothing here is skipped: mkdocs, mkdocs-material and mkdocstrings[python] are part of the
``dev`` extra, so a missing package is a failure, not a reason to pass.
"""

from __future__ import annotations

import functools
import importlib
import json
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
LAYERS = ("sets", "datadriven", "adjust", "llm", "sim")
MODULES = ("zonoreach",) + tuple(f"zonoreach.{layer}" for layer in LAYERS)
# A fenced block that opens with exactly ```python is executed; ```bash, ```text and
# others are not code of the package.
PYTHON_BLOCK = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(ROOT / "src"), env.get("PYTHONPATH", "")) if p
    )
    env["MPLBACKEND"] = "Agg"
    env["NO_MKDOCS_2_WARNING"] = "1"  # mkdocs-material's banner, not a build warning
    return env


@pytest.fixture(scope="module", autouse=True)
def _build(
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[tuple[subprocess.Popen[str], Path]]:
    """Start ``mkdocs build --strict`` into a temporary directory; the other tests overlap it."""
    out = tmp_path_factory.mktemp("site")
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml")]
    proc = subprocess.Popen(
        cmd + ["-d", str(out)],
        cwd=ROOT,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    yield proc, out
    if proc.poll() is None:  # a test failed before anything waited for the build
        proc.kill()
        proc.communicate()


@pytest.fixture(scope="module")
def site(_build: tuple[subprocess.Popen[str], Path]) -> Path:
    """Return the directory of the site built by ``mkdocs build --strict``."""
    proc, out = _build
    log, _ = proc.communicate(timeout=180)
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{log}"
    return out


@functools.cache
def _griffe_package() -> Any:
    """Return zonoreach loaded statically by griffe, the loader the API pages are built with."""
    import griffe

    return griffe.load("zonoreach", search_paths=[str(ROOT / "src")])


def _griffe_docstrings(module_name: str) -> tuple[list[str], dict[str, str | None]]:
    """Return the static ``__all__`` and the docstring griffe (the renderer) sees per export."""
    package = _griffe_package()
    module = package if module_name == "zonoreach" else package[module_name.split(".", 1)[1]]
    exports = [e if isinstance(e, str) else e.name for e in (module.exports or [])]
    docs: dict[str, str | None] = {}
    for name in exports:
        obj = module[name]
        doc = obj.docstring  # resolves re-exports to their definition
        docs[name] = doc.value if doc is not None else None
    return exports, docs


@pytest.mark.parametrize("module_name", MODULES)
def test_every_export_has_a_docstring_with_a_first_line(module_name: str) -> None:
    runtime = importlib.import_module(module_name).__all__
    exports, docs = _griffe_docstrings(module_name)
    # The renderer reads the source statically; it must see the same names as Python.
    assert sorted(exports) == sorted(runtime)
    missing = [n for n, d in docs.items() if not d or not d.strip().splitlines()[0].strip()]
    assert not missing, f"{module_name}: exports without a docstring first line: {missing}"


def _pages_with_code() -> list[Path]:
    return sorted(p for p in DOCS.rglob("*.md") if PYTHON_BLOCK.search(p.read_text("utf-8")))


def test_tutorial_has_code_to_run() -> None:
    # Guards the block pattern: if it matched nothing, the test below would pass vacuously.
    pages = _pages_with_code()
    assert DOCS / "tutorial.md" in pages
    assert len(PYTHON_BLOCK.findall((DOCS / "tutorial.md").read_text("utf-8"))) >= 5


@pytest.mark.parametrize("page", _pages_with_code(), ids=lambda p: str(p.relative_to(DOCS)))
def test_python_blocks_of_page_run(page: Path, tmp_path: Path) -> None:
    """Run a page's ``python`` blocks in order, in one fresh interpreter (one namespace)."""
    blocks = PYTHON_BLOCK.findall(page.read_text("utf-8"))
    script = tmp_path / "page.py"
    script.write_text("\n\n".join(blocks), encoding="utf-8")
    proc = subprocess.run(
        [sys.executable, str(script)],
        cwd=tmp_path,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, f"{page.relative_to(ROOT)} failed:\n{proc.stderr}"


def test_notebook_is_saved_without_outputs() -> None:
    nb = json.loads((DOCS / "notebooks" / "quickstart.ipynb").read_text("utf-8"))
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code, "the quickstart notebook has no code cells"
    assert all(c["outputs"] == [] and c["execution_count"] is None for c in code)
    source = "".join("".join(c["source"]) for c in code)
    for needed in ("collect_data", "LipschitzReach.fit", "SafetyFilter", ".plot("):
        assert needed in source, needed


# The site checks come last, so that the tests above run while mkdocs builds.
def _anchors(page: Path) -> set[str]:
    return set(re.findall(r'id="([^"]+)"', page.read_text(encoding="utf-8")))


def test_site_builds_strict(site: Path) -> None:
    for page in (
        "index.html",
        "tutorial/index.html",
        "results/index.html",
        "llm/index.html",
        "changelog/index.html",
        "contributing/index.html",
        "concepts/sets/index.html",
        "concepts/reachability/index.html",
        "concepts/guarantee/index.html",
    ):
        assert (site / page).is_file(), page
    # The snippets really were included (an unresolved include renders as nothing).
    assert "0.1.0" in (site / "changelog" / "index.html").read_text(encoding="utf-8")
    contributing = (site / "contributing" / "index.html").read_text(encoding="utf-8")
    assert "layering rule" in contributing.lower()


@pytest.mark.parametrize("layer", LAYERS)
def test_api_page_renders_every_export(site: Path, layer: str) -> None:
    module = importlib.import_module(f"zonoreach.{layer}")
    anchors = _anchors(site / "api" / layer / "index.html")
    missing = [n for n in module.__all__ if f"zonoreach.{layer}.{n}" not in anchors]
    assert not missing, (
        f"api/{layer}.md does not show {missing}; mkdocstrings hides objects without a "
        "docstring (a module constant needs a string literal right after it)"
    )


def test_top_level_exports_are_on_some_api_page(site: Path) -> None:
    import zonoreach

    anchors: set[str] = set()
    for page in (site / "api").rglob("index.html"):
        anchors |= _anchors(page)
    missing = []
    for name in zonoreach.__all__:
        obj = getattr(zonoreach, name)
        on_layer_page = any(
            getattr(importlib.import_module(f"zonoreach.{layer}"), name, None) is obj
            and name in importlib.import_module(f"zonoreach.{layer}").__all__
            for layer in LAYERS
        )
        module = getattr(obj, "__module__", None)
        if not (on_layer_page or f"zonoreach.{name}" in anchors or f"{module}.{name}" in anchors):
            missing.append(name)
    assert not missing, f"top-level names documented on no API page: {missing}"
