"""Figures as PNG, drawn on :class:`matplotlib.figure.Figure` objects.

The figures are built with matplotlib's object-oriented API, never through pyplot: saving a
``Figure`` renders it with the Agg canvas for PNG, so no backend is selected and a library
user's pyplot backend and open figures stay as they were. matplotlib is imported lazily.
Every figure gives a gain source the same colour (:func:`auvtune.plots.style.colour`).
"""

from auvtune.plots.loop import loop_png
from auvtune.plots.model import bode_png, discretisation_png, readings_png
from auvtune.plots.response import response_png
from auvtune.plots.results import convergence_png, pareto_png, robustness_png, validation_png
from auvtune.plots.style import envelope

__all__ = ["bode_png", "convergence_png", "discretisation_png", "envelope", "loop_png",
           "pareto_png",
           "readings_png", "response_png", "robustness_png", "validation_png"]
