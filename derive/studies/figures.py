"""What every study's figures share: the non-interactive backend and a deterministic PNG save
(no ``Software`` tag, which would carry matplotlib's version; nothing else varies run to run)."""

from __future__ import annotations

from pathlib import Path


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (no display needed; imported only when a study
    draws, so the rest of smcgen does not pay matplotlib's import time)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_png(fig, path: Path | str, dpi: int = 90) -> str:
    """Lay ``fig`` out tightly, write it to ``path`` as PNG, close it and return the file name.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The finished figure.
    path : Path or str
        Where to write it (a file in the study's temporary output folder).
    dpi : int
        Resolution.

    Returns
    -------
    str
        ``path``'s name, as the studies list their files.
    """
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=dpi, format="png", metadata={"Software": None})
    plt.close(fig)
    return Path(path).name
