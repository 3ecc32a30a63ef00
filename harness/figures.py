"""PNG figures (matplotlib's object API drawn by Agg: no pyplot state, no backend switch), written atomically.

The one way the harness makes a plot, so that analyses, sweeps, the inverse studies and error maps can be
drawn from any thread or worker without touching matplotlib's global state.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from harness.atomic import atomic_path

#: Pixels per inch of a saved figure unless its caller says otherwise.
DPI = 110


def figure(figsize: tuple[float, float], *, dpi: float = DPI, layout: str = "constrained") -> Figure:
    """A new figure (``layout`` as matplotlib's: ``"constrained"`` or ``"tight"``), drawn by Agg when saved."""
    fig = Figure(figsize=figsize, dpi=dpi, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | Path, dpi: float | None = None) -> None:
    """Write ``fig`` as a PNG to ``path`` atomically, at ``dpi`` (default: the figure's own)."""
    with atomic_path(path) as temporary:
        fig.savefig(temporary, format="png", dpi=dpi if dpi is not None else fig.dpi)
