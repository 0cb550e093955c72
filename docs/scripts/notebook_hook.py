"""MkDocs hook: execute the notebooks under ``docs/notebooks`` and publish them with outputs.

The repository keeps each notebook without outputs (``tests/test_docs.py`` checks it). At
build time this hook runs every ``docs/notebooks/*.ipynb`` top to bottom with the checked-out
``src/`` (``nbclient``, the same kernel ``pytest --nbmake`` uses) and adds a generated page
``notebooks/<name>.md``: the markdown cells as they are, each code cell as a ``python``
block followed by its printed output and its plots (PNG files next to the page). The page
then goes through the same Markdown and maths pipeline as every other page, so it looks
like the rest of the site and needs no Jupyter script or stylesheet. The ``.ipynb`` itself
is published beside it for download. A cell that raises (a failed ``assert`` included)
fails the build.
"""

from __future__ import annotations

import base64
import os
import tempfile
from pathlib import Path
from typing import Any

import nbformat
from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

NOTEBOOKS = "notebooks/"
INLINE_BACKEND = "module://matplotlib_inline.backend_inline"


def _fence(text: str, lang: str) -> str:
    ticks = "````" if "```" in text else "```"
    return f"{ticks}{lang}\n{text.rstrip()}\n{ticks}"


def execute(path: Path, src: Path) -> Any:
    """Return the notebook at ``path`` executed in a fresh kernel that imports ``src``."""
    nb = nbformat.read(path, as_version=4)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(src), env.get("PYTHONPATH", "")) if p)
    env["MPLBACKEND"] = INLINE_BACKEND  # plt.show() emits a PNG, whatever the caller set
    with tempfile.TemporaryDirectory() as cwd:
        client = NotebookClient(
            nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": cwd}}
        )
        try:
            client.execute(env=env)
        except CellExecutionError as exc:
            raise PluginError(f"{path.name} failed when the docs were built:\n{exc}") from exc
    return nb


def to_markdown(nb: Any, name: str) -> tuple[str, dict[str, bytes]]:
    """Return the page of an executed notebook and its images (file name -> PNG bytes)."""
    parts = [
        f"<!-- Generated from {name}.ipynb by docs/scripts/notebook_hook.py. -->",
    ]
    images: dict[str, bytes] = {}
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "markdown":
            parts.append(cell.source)
            if i == 0:
                parts.append(
                    f"This page is the notebook [`{name}.ipynb`]({name}.ipynb), run from top "
                    "to bottom when the documentation was built; the outputs and plots below "
                    "are from that run."
                )
            continue
        if cell.cell_type != "code" or not cell.source.strip():
            continue
        parts.append(_fence(cell.source, "python"))
        for j, out in enumerate(cell.get("outputs", [])):
            if out.output_type == "stream":
                parts.append(_fence(out.text, "text"))
            elif out.output_type in ("display_data", "execute_result"):
                data = out.get("data", {})
                if "image/png" in data:
                    file = f"cell{i:02d}_{j}.png"
                    images[file] = base64.b64decode(data["image/png"])
                    parts.append(f"![Output of the cell above]({name}_files/{file})")
                elif "text/plain" in data:
                    parts.append(_fence(data["text/plain"], "text"))
    return "\n\n".join(parts) + "\n", images


def on_files(files: Files, config: Any) -> Files:
    """Add a rendered page (and its images) for every notebook (the ``on_files`` event)."""
    src = Path(config.config_file_path).resolve().parent / "src"
    for file in list(files):
        uri = file.src_uri
        if not (uri.startswith(NOTEBOOKS) and uri.endswith(".ipynb")):
            continue
        stem = uri[: -len(".ipynb")]
        name = stem.rsplit("/", 1)[-1]
        page, images = to_markdown(execute(Path(file.abs_src_path), src), name)
        files.append(File.generated(config, f"{stem}.md", content=page))
        for image, data in images.items():
            files.append(File.generated(config, f"{stem}_files/{image}", content=data))
    return files
