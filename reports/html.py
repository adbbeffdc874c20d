"""Render a report Document as one self-contained HTML file (figures embedded as data URIs)."""

from __future__ import annotations

import base64
import html
import json
import os
from pathlib import Path

from robust_core.io.atomic import atomic_write_text

from .document import Document, Figure, Paragraph, Table

__all__ = ["render_html", "write_html"]

_CSS = """
body { font-family: system-ui, sans-serif; max-width: 62rem; margin: 2rem auto; padding: 0 1rem;
       color: #1b1f24; line-height: 1.45; }
h1 { font-size: 1.6rem; margin-bottom: 0.2rem; } .subtitle { color: #57606a; margin-top: 0; }
h2 { font-size: 1.2rem; border-bottom: 1px solid #d0d7de; padding-bottom: 0.2rem; margin-top: 2rem; }
table { border-collapse: collapse; margin: 0.8rem 0; font-size: 0.9rem; }
th, td { border: 1px solid #d0d7de; padding: 0.25rem 0.55rem; text-align: left; vertical-align: top;
         overflow-wrap: anywhere; }
th { background: #f6f8fa; } caption { caption-side: bottom; color: #57606a; font-size: 0.85rem; text-align: left; }
figure { margin: 1rem 0; } figure img { max-width: 100%; } figcaption { color: #57606a; font-size: 0.85rem; }
"""


def _block(block) -> str:
    if isinstance(block, Paragraph):
        return f"<p>{html.escape(block.text)}</p>"
    if isinstance(block, Table):
        head = "".join(f"<th>{html.escape(h)}</th>" for h in block.header)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in block.rows)
        cap = f"<caption>{html.escape(block.caption)}</caption>" if block.caption else ""
        return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
    if isinstance(block, Figure):
        data = base64.b64encode(block.png).decode("ascii")
        width = f"{100 * block.width_frac:.0f}%"
        axes = html.escape(json.dumps(block.axes), quote=True)
        return (
            f'<figure data-axes="{axes}"><img style="width:{width}" alt="{html.escape(block.caption)}" '
            f'src="data:image/png;base64,{data}"><figcaption>{html.escape(block.caption)}'
            f"</figcaption></figure>"
        )
    raise TypeError(f"unknown report block {type(block).__name__}")


def render_html(doc: Document) -> str:
    parts = [
        f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(doc.title)}"
        f"</title><style>{_CSS}</style></head><body><h1>{html.escape(doc.title)}</h1>"
    ]
    if doc.subtitle:
        parts.append(f"<p class='subtitle'>{html.escape(doc.subtitle)}</p>")
    for section in doc.sections:
        parts.append(f"<h2>{html.escape(section.title)}</h2>")
        parts.extend(_block(b) for b in section.blocks)
    parts.append("</body></html>")
    return "\n".join(parts)


def write_html(doc: Document, path: str | os.PathLike) -> Path:
    return atomic_write_text(path, render_html(doc))
