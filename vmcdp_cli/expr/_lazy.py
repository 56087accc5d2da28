"""A module imported on first attribute access (sympy costs about a second at start-up; built-in systems never need it)."""

from __future__ import annotations

import importlib


class LazyModule:
    """Stands for the module ``name``; the first attribute access imports it."""

    def __init__(self, name: str):
        self._name = name

    def __getattr__(self, attr: str):
        return getattr(importlib.import_module(self._name), attr)


sympy = LazyModule("sympy")
