"""Blade models: physics only, returned as LinearSystem / NonlinearSystem objects."""

from .flaplag import flap_lag
from .flapping import flapping
from .trim import trim

__all__ = ["flap_lag", "flapping", "trim"]
