"""PNG figure output for the analyses (matplotlib's Agg renderer, no pyplot state), written atomically."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from harness.imageio import atomic_path


def figure(figsize: tuple[float, float]) -> Figure:
    """A new figure with a constrained layout, drawn by Agg when saved."""
    return Figure(figsize=figsize, layout="constrained")


def save_figure(fig: Figure, path: Path, dpi: int = 110) -> None:
    """Write ``fig`` as a PNG to ``path`` atomically."""
    with atomic_path(path) as temporary:
        fig.savefig(temporary, format="png", dpi=dpi)
