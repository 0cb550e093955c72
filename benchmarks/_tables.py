"""Writing a benchmark's markdown results table (benchmarks/results/*.md)."""

from __future__ import annotations

from pathlib import Path


def write_markdown_table(path: Path, caption: str, header: str, rows: list[str]) -> None:
    """Write ``caption``, a blank line, the table ``header`` (``| a | b |``) with its rule
    and the ``rows`` to ``path``; nothing if there are no rows."""
    if not rows:
        return
    rule = "|" + "---|" * (header.count("|") - 1)
    path.parent.mkdir(exist_ok=True)
    path.write_text("\n".join([caption, "", header, rule, *rows]) + "\n")
