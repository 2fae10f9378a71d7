"""The one matplotlib helper every figure module shares: the Agg backend, imported when a
figure is drawn (a command that draws none never imports matplotlib), and one way to save."""
from __future__ import annotations


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display is needed or opened)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path) -> None:
    """Lay out, write at the figures' one resolution, and close (a long run draws many)."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
