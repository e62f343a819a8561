"""Figures as PNG files: one look for every plot of the package (matplotlib, loaded lazily)."""

from typing import Any

from .files import atomic_output


def new_figure(width: float, height: float) -> Any:
    """
    Return a matplotlib Figure drawn with Agg, without pyplot's global state.

    :param width: inches.
    :param height: inches.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), layout='constrained')
    FigureCanvasAgg(figure)
    return figure


def save_png(figure: Any, path: str) -> None:
    """
    Write the figure as PNG, atomically.

    :param figure: a figure from :func:`new_figure`.
    :param path: the file.
    """
    with atomic_output(path, binary=True) as stream:
        figure.savefig(stream, format='png', dpi=100)
