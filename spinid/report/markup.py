"""A deliberately small Markdown subset rendered to escaped HTML.

Supported: paragraphs (blank-line separated), ``-``/``*`` bullet lists, ``1.`` numbered
lists, ``**bold**``, ``*italic*`` and ```code```. Everything else is plain text. All text is
HTML-escaped *before* inline markup is applied, so user text can never inject markup.
"""

from __future__ import annotations

import re
from html import escape

from markupsafe import Markup

_CODE = re.compile(r"`([^`]+)`")
_BOLD = re.compile(r"\*\*(.+?)\*\*")
_ITALIC = re.compile(r"(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])")
_BULLET = re.compile(r"^\s*[-*]\s+(.*)$")
_NUMBERED = re.compile(r"^\s*\d+[.)]\s+(.*)$")


def inline(text: str) -> Markup:
    """Escape ``text`` and apply the inline subset (code, bold, italic)."""
    out = escape(text.replace("\x00", ""), quote=True)
    codes: list[str] = []

    def _stash(m: re.Match) -> str:
        codes.append(m.group(1))
        return f"\x00{len(codes) - 1}\x00"

    out = _CODE.sub(_stash, out)
    out = _BOLD.sub(r"<strong>\1</strong>", out)
    out = _ITALIC.sub(r"<em>\1</em>", out)
    out = re.sub(r"\x00(\d+)\x00", lambda m: f"<code>{codes[int(m.group(1))]}</code>", out)
    return Markup(out)


def render(text: str) -> Markup:
    """Render a block of the Markdown subset to HTML (paragraphs and lists).

    Parameters
    ----------
    text : str
        Plain text or Markdown-subset text from the caller; escaped.

    Returns
    -------
    markupsafe.Markup
        Safe HTML.
    """
    html: list[str] = []
    for block in re.split(r"\n\s*\n", text.strip()):
        lines = [ln for ln in block.splitlines() if ln.strip()]
        if not lines:
            continue
        for pattern, tag in ((_BULLET, "ul"), (_NUMBERED, "ol")):
            if all(pattern.match(ln) for ln in lines):
                items = "".join(f"<li>{inline(pattern.match(ln).group(1))}</li>" for ln in lines)
                html.append(f"<{tag}>{items}</{tag}>")
                break
        else:
            html.append("<p>" + "<br>".join(str(inline(ln.strip())) for ln in lines) + "</p>")
    return Markup("\n".join(html))
