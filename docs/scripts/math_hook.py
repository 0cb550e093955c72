"""MkDocs hook: render the pages' LaTeX to MathML at build time, so no page loads MathJax.

``pymdownx.arithmatex`` (``generic: true``) leaves every formula in the HTML as
``<span class="arithmatex">\\( ... \\)</span>`` (inline) or
``<div class="arithmatex">\\[ ... \\]</div>`` (display). This hook replaces the LaTeX inside
with MathML from ``latex2mathml`` (a pure-Python package of the ``dev`` extra). Browsers
render MathML natively, so the site needs no script, no font and no network for its maths.
A formula that ``latex2mathml`` cannot convert fails the build and names the page.
"""

from __future__ import annotations

import html
import re
from typing import Any

from latex2mathml.converter import convert
from mkdocs.exceptions import PluginError

_MATH = re.compile(r'<(span|div) class="arithmatex">(.*?)</\1>', re.S)
_DELIMITED = re.compile(r"^\s*\\[(\[](.*)\\[)\]]\s*$", re.S)
# latex2mathml keeps the backslash of ``\_`` inside \text{...} and \texttt{...}.
_TEXT = re.compile(r"\\(text|texttt|textrm|textit|textbf|mathrm|mathtt)\{([^{}]*)\}")
# A backslash at the end of a line is TeX's control space; latex2mathml prints it.
_CONTROL_SPACE = re.compile(r"(?<!\\)\\\n")


def _clean(tex: str) -> str:
    tex = _CONTROL_SPACE.sub(r"\\ ", tex)
    return _TEXT.sub(lambda m: "\\" + m[1] + "{" + m[2].replace(r"\_", "_") + "}", tex)


def to_mathml(tex: str, display: bool) -> str:
    """Return the MathML of one LaTeX formula (without its ``\\( \\)`` or ``\\[ \\]``)."""
    return convert(_clean(tex), display="block" if display else "inline")


def render_math(content: str, where: str = "a page") -> str:
    """Return ``content`` with every arithmatex formula replaced by its MathML."""

    def replace(match: re.Match[str]) -> str:
        tag, inner = match[1], html.unescape(match[2])
        delimited = _DELIMITED.match(inner)
        tex = delimited[1] if delimited else inner
        try:
            mathml = to_mathml(tex, display=tag == "div")
        except Exception as exc:  # any converter failure is a build error
            raise PluginError(f"{where}: cannot render the formula {tex!r}: {exc}") from exc
        return f'<{tag} class="arithmatex">{mathml}</{tag}>'

    return _MATH.sub(replace, content)


def _titles(items: Any) -> None:
    """Render formulas in the table of contents too (a heading like ``... \\(Z_L\\)``)."""
    for item in items:
        if "\\(" in item.title:
            item.title = re.sub(
                r"\\\((.*?)\\\)",
                lambda m: to_mathml(html.unescape(m[1]), display=False),
                item.title,
            )
        _titles(item.children)


def on_page_content(html_: str, page: Any, config: Any, files: Any) -> str:
    """Replace the page's LaTeX by MathML (the MkDocs ``on_page_content`` event)."""
    where = page.file.src_uri
    _titles(page.toc)
    return render_math(html_, where)
