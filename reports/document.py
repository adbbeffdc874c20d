"""A report as plain data: sections of paragraphs, tables and figures.

One document feeds both renderers (``reports.html`` and ``reports.pdf``), so the HTML and the
PDF always carry the same content.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field

__all__ = ["Paragraph", "Table", "Figure", "Section", "Document", "figure_from_matplotlib"]


@dataclass
class Paragraph:
    text: str


@dataclass
class Table:
    header: list[str]
    rows: list[list[str]]
    caption: str = ""


@dataclass
class Figure:
    png: bytes
    caption: str
    width_frac: float = 1.0
    """Width as a fraction of the text width."""
    axes: list[dict] = field(default_factory=list)
    """What each plot area of the picture shows: ``{"x": label, "y": label, "image": bool}``
    (and ``"z"`` for 3-D), taken from the matplotlib figure it was drawn from (colour bars
    left out); empty for a picture embedded from a file."""


Block = Paragraph | Table | Figure


@dataclass
class Section:
    title: str
    blocks: list[Block] = field(default_factory=list)

    def add(self, block: Block) -> "Section":
        self.blocks.append(block)
        return self


@dataclass
class Document:
    title: str
    subtitle: str = ""
    sections: list[Section] = field(default_factory=list)

    def section(self, title: str) -> Section:
        s = Section(title)
        self.sections.append(s)
        return s


def figure_from_matplotlib(fig, caption: str, width_frac: float = 1.0, dpi: int = 110) -> Figure:
    """Render a matplotlib figure to PNG bytes and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    axes = [_axes_of(ax) for ax in fig.axes if ax.get_visible() and not hasattr(ax, "_colorbar")]
    plt.close(fig)
    return Figure(buf.getvalue(), caption, width_frac, axes)


def _axes_of(ax) -> dict:
    out = {"x": ax.get_xlabel(), "y": ax.get_ylabel(), "image": bool(ax.images)}
    if hasattr(ax, "get_zlabel"):
        out["z"] = ax.get_zlabel()
    return out
