"""Blade models: physics only, returned as LinearSystem / NonlinearSystem objects."""

from .flapping import flapping

__all__ = ["flapping"]
