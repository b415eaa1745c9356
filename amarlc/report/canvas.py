"""The figure canvas every picture is drawn on: matplotlib's Agg, no pyplot, deterministic PNG bytes.

Its own module so that the learning curves (`experiments/report.py`, drawn at the end of every `amarlc train`)
import matplotlib only, not the abstraction graph's and the front's pictures (networkx, the synthesis stage)."""

from __future__ import annotations

import io

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

COLORS = ["#1f77b4", "#2ca02c", "#d62728", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2"]


def new_figure(width: float = 6.5, height: float = 4.8, dpi: int = 110) -> Figure:
    """A figure of its own on the Agg canvas (never pyplot's global state)."""
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def png_bytes(fig: Figure) -> bytes:
    """The figure as PNG, laid out, with no software tag (the same figure gives the same bytes)."""
    png = io.BytesIO()
    if fig.get_layout_engine() is None:  # a figure laid out by its own engine (constrained) keeps it
        fig.tight_layout()
    fig.savefig(png, format="png", metadata={"Software": None})
    return png.getvalue()
