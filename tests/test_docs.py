"""The documentation: the site builds strictly, its code runs, every export is documented.

Nothing here is skipped: mkdocs, mkdocs-material and mkdocstrings[python] are part of the
``dev`` extra, so a missing package is a failure, not a reason to pass.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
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
LAYERS = ("sets", "datadriven", "experimental", "adjust", "llm", "sim")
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
    log, _ = proc.communicate(timeout=300)  # the build runs the quickstart notebook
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
        "notebooks/quickstart/index.html",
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


# --- The site works offline and shows pictures ------------------------------------------

# What makes a browser fetch something while it loads a page: <script src>, <link href>
# (stylesheets, fonts, icons), <img>/<source>/<iframe> src, and CSS url(...)/@import.
_LOADS = re.compile(
    r"<(?:script|img|iframe|source|embed|audio|video)\b[^>]*?\bsrc\s*=\s*[\"']?([^\"'\s>]+)"
    r"|<link\b[^>]*?\bhref\s*=\s*[\"']?([^\"'\s>]+)"
    r"|url\(\s*[\"']?([^\"')\s]+)"
    r"|@import\s+[\"']([^\"']+)",
    re.I,
)
_REMOTE = re.compile(r"^(?:[a-z][a-z0-9+.-]*:)?//", re.I)  # http://, https://, //host


def external_loads(text: str) -> list[str]:
    """Return the remote URLs a browser would load for an HTML page or a stylesheet."""
    urls = (next(g for g in m.groups() if g) for m in _LOADS.finditer(text))
    return [u for u in urls if _REMOTE.match(u)]


def test_external_loads_finds_remote_scripts_and_stylesheets() -> None:
    # The site check below passes only if this finder works: it must see every form.
    page = (
        '<script src="https://cdn.example/mathjax.js"></script>'
        "<link rel=stylesheet href=//fonts.example/css>"
        '<img src="http://example/x.png"><style>@import "https://example/a.css";</style>'
        "<div style=\"background: url('https://example/b.png')\"></div>"
        '<script src="../assets/bundle.js"></script><a href="https://example/">a link</a>'
    )
    assert len(external_loads(page)) == 5
    assert external_loads('<link href="../assets/main.css"><img src="data:image/png;x">') == []


def test_site_loads_nothing_from_the_network(site: Path) -> None:
    found = {}
    for path in sorted(site.rglob("*")):
        if path.suffix in (".html", ".css") and path.is_file():
            urls = external_loads(path.read_text(encoding="utf-8", errors="replace"))
            if urls:
                found[str(path.relative_to(site))] = sorted(set(urls))
    assert not found, f"pages that load from the network: {found}"


def test_maths_is_mathml_rendered_at_build_time(site: Path) -> None:
    total = 0
    for page in sorted(site.rglob("index.html")):
        html = page.read_text(encoding="utf-8")
        formulas = re.findall(r'<(span|div) class="arithmatex">(.*?)</\1>', html, re.S)
        raw = [body[:60] for _, body in formulas if not body.lstrip().startswith("<math")]
        assert not raw, f"{page.relative_to(site)}: LaTeX left for a script to render: {raw}"
        total += len(formulas)
    # Every concept page is full of formulas; the notebook's $...$ are converted too.
    for page in ("concepts/sets", "concepts/reachability", "notebooks/quickstart"):
        html = (site / page / "index.html").read_text(encoding="utf-8")
        assert html.count('<math xmlns="http://www.w3.org/1998/Math/MathML"') >= 3, page
    assert total >= 100
    sets = (site / "concepts" / "sets" / "index.html").read_text(encoding="utf-8")
    # (P): v^* = min {...}: a superscript star on v, as MathML, not as text.
    assert re.search(r"<msup><mi>v</mi><mo>(&#x0002A;|\*|&#x02217;)</mo></msup>", sets)


def _images(page: Path, site: Path) -> list[Path]:
    """Return the local files of a built page's <img> tags (all of which must exist)."""
    srcs = re.findall(r'<img\b[^>]*?\bsrc="([^"]+)"', page.read_text(encoding="utf-8"))
    files = [(page.parent / src).resolve() for src in srcs if not src.startswith("data:")]
    missing = [str(f) for f in files if not f.is_file()]
    assert not missing, f"{page.relative_to(site)}: images not in the site: {missing}"
    return files


def _is_png(path: Path) -> bool:
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 2000


def test_notebook_page_shows_outputs_and_plots(site: Path) -> None:
    page = site / "notebooks" / "quickstart" / "index.html"
    nb = json.loads((DOCS / "notebooks" / "quickstart.ipynb").read_text("utf-8"))
    shows = sum("plt.show()" in "".join(c["source"]) for c in nb["cells"])
    plots = [f for f in _images(page, site) if "quickstart_files" in f.parts]
    assert shows >= 4 and len(plots) == shows and all(_is_png(f) for f in plots)
    html = page.read_text(encoding="utf-8")
    # Printed output of the run, not only the code that prints it.
    assert re.search(r"status: (adjusted|backup)", html)
    assert "smallest gap between the robot" in html and re.search(r"gap.*?: 0\.\d{3} m", html)
    assert (site / "notebooks" / "quickstart.ipynb").is_file()  # published for download


@pytest.mark.parametrize(
    "page",
    sorted(p.stem for p in (DOCS / "concepts").glob("*.md")) + ["index"],
)
def test_concept_pages_and_home_have_a_figure(site: Path, page: str) -> None:
    built = site / ("index.html" if page == "index" else f"concepts/{page}/index.html")
    figures = [f for f in _images(built, site) if f.parent.name == "figures"]
    assert figures and all(_is_png(f) for f in figures), page


def _figure_script() -> Any:
    spec = importlib.util.spec_from_file_location(
        "make_figures", DOCS / "scripts" / "make_figures.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_figures_are_drawn_by_the_script() -> None:
    """Every committed figure has a function in docs/scripts/make_figures.py, and is used."""
    module = _figure_script()
    committed = {p.stem for p in (DOCS / "figures").glob("*")}
    assert committed == set(module.FIGURES)
    text = "".join(p.read_text("utf-8") for p in DOCS.rglob("*.md"))
    unused = [name for name in committed if f"figures/{name}.png" not in text]
    assert not unused, f"figures no page shows: {unused}"


def test_figure_script_still_runs_against_the_library(tmp_path: Path) -> None:
    # The two cheap figures (about 2 s); they use the names most likely to be renamed.
    assert _figure_script().main(["--out", str(tmp_path), "sets", "filter_step"]) == 0
    assert all(_is_png(tmp_path / f"{name}.png") for name in ("sets", "filter_step"))


def test_table1_is_split_into_tables_that_fit_the_page(site: Path) -> None:
    html = (site / "results" / "index.html").read_text(encoding="utf-8")
    headers = [re.split(r"</tr>", t)[0] for t in re.findall(r"<table>(.*?)</table>", html, re.S)]
    table1 = [h for h in headers if "median (ms)" in h]
    widths = [len(re.findall(r"<th\b", h)) for h in table1]
    # Timing, comparison with the paper and the baseline, scaling: 12 columns became 8 + 9.
    assert len(table1) == 3 and max(widths) <= 9, widths
    assert any("p99 (ms)" in h for h in table1) and any("x baseline" in h for h in table1)
    assert "Missing tables" not in html


@pytest.mark.parametrize("layer", LAYERS)
def test_api_page_opens_with_classes_and_lists_constants_last(site: Path, layer: str) -> None:
    module = importlib.import_module(f"zonoreach.{layer}")
    html = (site / "api" / layer / "index.html").read_text(encoding="utf-8")
    order = re.findall(rf'id="zonoreach\.{layer}\.([A-Za-z_][A-Za-z0-9_]*)"', html)
    order = list(dict.fromkeys(order))  # first appearance of each documented name
    constants = [n for n in order if n.isupper()]
    assert order and not order[0].isupper(), f"api/{layer} opens with {order[:3]}"
    assert order[len(order) - len(constants) :] == constants, "constants are not last"
    # The second directive (constants) leaves out the module docstring the first one shows.
    probe = (module.__doc__ or "").strip().splitlines()[0].split("`")[0][:40]
    assert len(probe) >= 15 and html.count(probe) == 1, "module docstring shown twice"
