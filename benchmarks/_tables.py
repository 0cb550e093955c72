"""Writing a benchmark's markdown results table (benchmarks/results/*.md)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest


def write_markdown_table(path: Path, caption: str, header: str, rows: list[str]) -> None:
    """Write ``caption``, a blank line, the table ``header`` (``| a | b |``) with its rule
    and the ``rows`` to ``path``; nothing if there are no rows."""
    if not rows:
        return
    rule = "|" + "---|" * (header.count("|") - 1)
    path.parent.mkdir(exist_ok=True)
    path.write_text("\n".join([caption, "", header, rule, *rows]) + "\n")


def table_writer(path: Path, caption: str, header: str, rows: list[str], sort: bool = False) -> Any:
    """Return a module-scoped autouse fixture that writes the ``rows`` the module's
    benchmarks collected (sorted if ``sort``) once they have all run."""

    @pytest.fixture(scope="module", autouse=True)
    def _write_table() -> Iterator[None]:
        yield
        write_markdown_table(path, caption, header, sorted(rows) if sort else rows)

    return _write_table
