"""Blade models: physics only, returned as LinearSystem / NonlinearSystem objects."""

from .flapping import flapping
from .flaplag import flap_lag

__all__ = ["flapping", "flap_lag"]
