"""Blade models: physics only, returned as LinearSystem / NonlinearSystem objects."""

from .flaplag import flap_lag
from .flapping import flapping
from .synthetic import blade_chain
from .trim import trim

__all__ = ["blade_chain", "flap_lag", "flapping", "trim"]
