"""What every figure of the project shares: writing one, and a figure that says why it is empty.

The stages' figures are drawn with matplotlib's Agg backend (no display) and written as PNG.
"""

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.figure import Figure


def figure_png(figure: Figure, dpi: int = 110) -> bytes:
    """A figure as PNG bytes, and closed; fast zlib compression (level 1): a weight edit redraws figures."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi, pil_kwargs={"compress_level": 1})
    plt.close(figure)
    return buffer.getvalue()


def note_figure(note: str, title: str) -> Figure:
    """An empty figure titled `title` that says `note` (why it is empty)."""
    fig, ax = plt.subplots(figsize=(11.5, 3.6))
    ax.text(0.5, 0.5, note, ha="center", va="center", transform=ax.transAxes, fontsize=12)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title)
    fig.tight_layout()
    return fig
