"""Views of runs, drawn from saved trajectories (never from controller internals):
matplotlib figures (:mod:`~flexctrl.views.figures`) and the Meshcat scene, its server
process and HTML export (:mod:`~flexctrl.views.meshcat`, imported on first use: it
imports meshcat)."""

from .figures import response_figure, save, vs_figure

__all__ = ["response_figure", "save", "vs_figure"]
