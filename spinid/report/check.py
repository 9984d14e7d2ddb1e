"""Structural check of a written report using only :mod:`html.parser` (no browser).

Used by the test suite and usable on any report: balanced and properly nested tags, the
section order, the embedded images and every ``src``/``href`` (which must stay inside
the file). Independent of the renderer: it reads the HTML text only.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass, field
from html.parser import HTMLParser

VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source",
        "track", "wbr"}


@dataclass
class Parsed:
    """What the tests look at in a rendered report."""

    sections: list[tuple[str, str]] = field(default_factory=list)  # (id, data-section)
    images: list[dict] = field(default_factory=list)
    urls: list[str] = field(default_factory=list)                  # every src/href value
    scripts: int = 0
    text: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    doctype: bool = False


class _Checker(HTMLParser):
    """Collects sections, images, URLs and nesting errors while parsing."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.out = Parsed()
        self.stack: list[str] = []

    def handle_decl(self, decl: str) -> None:
        self.out.doctype = decl.lower() == "doctype html"

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "section":
            self.out.sections.append((a.get("id", ""), a.get("data-section", "")))
        if tag == "img":
            self.out.images.append(a)
        if tag == "script":
            self.out.scripts += 1
        for key in ("src", "href"):
            if key in a:
                self.out.urls.append(a[key])
        if tag not in VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):
        if tag not in VOID:
            self.out.errors.append(f"self-closed non-void <{tag}/>")
        self.handle_starttag(tag, attrs)
        if tag not in VOID:
            self.stack.pop()

    def handle_endtag(self, tag):
        if tag in VOID:
            self.out.errors.append(f"end tag for void element </{tag}>")
            return
        if not self.stack or self.stack[-1] != tag:
            self.out.errors.append(f"</{tag}> closes <{self.stack[-1] if self.stack else None}>"
                                   f" at {self.getpos()}")
            return
        self.stack.pop()

    def handle_data(self, data):
        if data.strip():
            self.out.text.append(data.strip())


def parse(html: str) -> Parsed:
    """Parse ``html``; ``errors`` lists unbalanced or misnested tags."""
    p = _Checker()
    p.feed(html)
    p.close()
    if p.stack:
        p.out.errors.append(f"unclosed tags at end: {p.stack}")
    return p.out


def png_size(data_uri: str) -> tuple[int, int]:
    """Decode a ``data:image/png;base64,`` URI and return (width, height) from its IHDR.

    Raises
    ------
    ValueError
        If the URI is not base64 PNG data or the PNG lacks its signature, IHDR or IEND.
    """
    head, _, payload = data_uri.partition(",")
    if head != "data:image/png;base64":
        raise ValueError(f"not a base64 PNG data URI: {head[:40]!r}")
    raw = base64.b64decode(payload, validate=True)
    if raw[:8] != b"\x89PNG\r\n\x1a\n" or raw[12:16] != b"IHDR":
        raise ValueError("data URI does not hold a PNG (bad signature or no IHDR)")
    if raw[-8:-4] != b"IEND":
        raise ValueError("PNG is truncated (no IEND chunk)")
    return int.from_bytes(raw[16:20], "big"), int.from_bytes(raw[20:24], "big")
