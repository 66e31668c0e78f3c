"""Blade models: physics only, returned as LinearSystem / NonlinearSystem objects."""

from .flapping import flapping
from .flaplag import flap_lag
from .trim import trim

__all__ = ["flapping", "flap_lag", "trim"]
