"""Render a report Document as a PDF with ReportLab (text stays text, so it can be searched
and read back)."""

from __future__ import annotations

import io
import os
from pathlib import Path
from xml.sax.saxutils import escape

from robust_core.io.atomic import atomic_write_bytes

from .document import Document, Figure, Paragraph, Table

__all__ = ["render_pdf", "write_pdf"]


def render_pdf(doc: Document) -> bytes:
    from reportlab.lib.pagesizes import A4
    from reportlab.lib.units import mm
    from reportlab.platypus import Paragraph as RLParagraph
    from reportlab.platypus import SimpleDocTemplate

    styles, regular = _styles()
    buf = io.BytesIO()
    page = SimpleDocTemplate(
        buf,
        pagesize=A4,
        leftMargin=16 * mm,
        rightMargin=16 * mm,
        topMargin=14 * mm,
        bottomMargin=14 * mm,
        title=doc.title,
    )
    width = page.width
    story = [RLParagraph(escape(doc.title), styles["Title"])]
    if doc.subtitle:
        story.append(RLParagraph(escape(doc.subtitle), styles["Italic"]))
    for section in doc.sections:
        story.append(RLParagraph(escape(section.title), styles["Heading2"]))
        for block in section.blocks:
            if isinstance(block, Paragraph):
                story.append(RLParagraph(escape(block.text), styles["BodyText"]))
            elif isinstance(block, Table):
                story += _table_flowables(block, styles, width, regular)
            elif isinstance(block, Figure):
                story.append(_figure_flowable(block, styles, width))
            else:
                raise TypeError(f"unknown report block {type(block).__name__}")
    from reportlab import rl_config

    # the images as binary streams, not ASCII85 text: ReportLab's pure-Python encoder (its C
    # accelerator is a separate package) took half the report's time; the PDF shows the same
    a85, rl_config.useA85 = rl_config.useA85, 0
    try:
        page.build(story)
    finally:
        rl_config.useA85 = a85
    return buf.getvalue()


def _styles():
    """ReportLab's sample styles in the report's fonts, with the ``cell``, ``small`` and
    ``caption`` styles added: returns (styles, the regular font's name)."""
    from reportlab.lib import colors
    from reportlab.lib.styles import getSampleStyleSheet

    styles = getSampleStyleSheet()
    regular, bold = _fonts()
    for st in styles.byName.values():
        if not hasattr(st, "fontName"):
            continue  # list styles take their paragraphs' font
        st.fontName = bold if "Bold" in st.fontName or st.name.startswith(("Heading", "Title")) else regular
    styles.add(styles["BodyText"].clone("cell", fontSize=7.5, leading=9))
    styles.add(styles["BodyText"].clone("small", fontSize=6, leading=7.2))
    styles.add(styles["BodyText"].clone("caption", fontSize=8, leading=10, textColor=colors.grey))
    return styles, regular


def _table_flowables(block: Table, styles, width: float, regular: str) -> list:
    """A table (its header repeated on every page), its caption and the space after it."""
    from reportlab.lib import colors
    from reportlab.lib.units import mm
    from reportlab.platypus import Paragraph as RLParagraph
    from reportlab.platypus import Spacer, TableStyle
    from reportlab.platypus import Table as RLTable

    style = styles["cell"] if len(block.header) < 9 else styles["small"]
    data = [[RLParagraph(f"<b>{escape(h)}</b>", style) for h in block.header]]
    data += [[RLParagraph(escape(str(c)), style) for c in row] for row in block.rows]
    t = RLTable(data, repeatRows=1, colWidths=_column_widths(block, width, regular, style.fontSize))
    t.setStyle(
        TableStyle(
            [
                ("GRID", (0, 0), (-1, -1), 0.4, colors.lightgrey),
                ("BACKGROUND", (0, 0), (-1, 0), colors.whitesmoke),
                ("VALIGN", (0, 0), (-1, -1), "TOP"),
            ]
        )
    )
    out = [t]
    if block.caption:
        out.append(RLParagraph(escape(block.caption), styles["caption"]))
    return out + [Spacer(1, 4 * mm)]


def _figure_flowable(block: Figure, styles, width: float):
    """A figure at ``block.width_frac`` of the text width (at most 200 mm high) with its caption,
    kept on one page."""
    from reportlab.lib.units import mm
    from reportlab.lib.utils import ImageReader
    from reportlab.platypus import Image, KeepTogether, Spacer
    from reportlab.platypus import Paragraph as RLParagraph

    reader = ImageReader(io.BytesIO(block.png))
    iw, ih = reader.getSize()
    w = width * block.width_frac
    h = w * ih / iw
    if h > 200 * mm:
        w, h = w * 200 * mm / h, 200 * mm
    return KeepTogether(
        [
            Image(io.BytesIO(block.png), width=w, height=h),
            RLParagraph(escape(block.caption), styles["caption"]),
            Spacer(1, 3 * mm),
        ]
    )


def _fonts() -> tuple[str, str]:
    """DejaVu Sans (regular, bold), the TTF matplotlib ships in mpl-data, registered once: the
    PDF's 14 standard fonts have no ρ, ζ, ∞ or ≤ (WinAnsi encoding), which the reports write."""
    from pathlib import Path

    import matplotlib
    from reportlab.pdfbase import pdfmetrics
    from reportlab.pdfbase.ttfonts import TTFont

    names = ("DejaVuSans", "DejaVuSans-Bold")
    registered = pdfmetrics.getRegisteredFontNames()
    folder = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
    for name in names:
        if name not in registered:
            pdfmetrics.registerFont(TTFont(name, str(folder / f"{name}.ttf")))
    pdfmetrics.registerFontFamily(names[0], normal=names[0], bold=names[1], italic=names[0], boldItalic=names[1])
    return names


def _column_widths(table: Table, width: float, font: str = "DejaVuSans", size: float = 7.5) -> list[float]:
    """Widths proportional to each column's content as set in ``font``: its longest word
    (numbers, ids and statuses stay whole) or, for short cells such as "0.5 [0.12, 0.88]", the
    whole cell, and its header's longest word (bold); capped so no column crowds the rest."""
    from reportlab.pdfbase.pdfmetrics import stringWidth

    cap, pad = stringWidth("m" * 22, font, size), 8.0
    weights = []
    for i, head in enumerate(table.header):
        cells = [str(r[i]) for r in table.rows]
        texts = [w for c in cells for w in c.split()] + [c for c in cells if len(c) <= 18]
        need = max(
            [stringWidth(t, font, size) for t in texts]
            + [stringWidth(w, font + "-Bold", size) for w in head.split()]
            + [stringWidth("m" * 4, font, size)]
        )
        weights.append(min(need, cap) + pad)
    return [n * width / sum(weights) for n in weights]


def write_pdf(doc: Document, path: str | os.PathLike) -> Path:
    return atomic_write_bytes(path, render_pdf(doc))
