"""Figures of the package's reports (report.html, the figures of ``pushbroom compare``) as PNG bytes.

matplotlib is the ``plots`` extra: :func:`figures_available` says whether it is installed.
Figures are made on an Agg canvas of their own (no pyplot: no global figure state, no display,
nothing to close).  Ids and names come from the user's files, and a ``$`` in them starts
matplotlib's mathtext, whose parser refuses most such strings at draw time (``img$_^$1`` raised
a ValueError from ``savefig``): a text with a ``$`` that is not valid mathtext is drawn as it
is.  Valid mathtext is kept (matplotlib's own log-axis tick labels are mathtext).
"""

from __future__ import annotations

import importlib.util
import io

__all__ = ["figures_available", "new_figure", "png_bytes"]


def figures_available() -> bool:
    """True when matplotlib is installed (the ``plots`` extra)."""
    return importlib.util.find_spec("matplotlib") is not None


def new_figure(width_in: float, height_in: float, dpi: float = 100, layout=None):
    """A ``matplotlib.figure.Figure`` of ``width_in`` x ``height_in`` inches on its own Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width_in, height_in), dpi=dpi, layout=layout)
    FigureCanvasAgg(figure)
    return figure


def _is_mathtext(string: str) -> bool:
    from matplotlib.mathtext import MathTextParser

    try:
        MathTextParser("path").parse(string, dpi=72)
    except ValueError:
        return False
    return True


def png_bytes(figure, dpi: float = 100, tight: bool = False) -> bytes:
    """The PNG of ``figure``; a text with a ``$`` that mathtext cannot parse is drawn literally."""
    from matplotlib.text import Text

    for text in figure.findobj(Text):
        string = text.get_text()
        if "$" in string and not _is_mathtext(string):
            text.set_parse_math(False)
    out = io.BytesIO()
    figure.savefig(out, format="png", dpi=dpi, **({"bbox_inches": "tight"} if tight else {}))
    return out.getvalue()
