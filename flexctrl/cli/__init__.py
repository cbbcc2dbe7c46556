"""The ``flexctrl`` command: one module per command group, assembled by
:func:`build_parser`; :func:`main` is the console script."""

from .main import build_parser, main

__all__ = ["build_parser", "main"]
