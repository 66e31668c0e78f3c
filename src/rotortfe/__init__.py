"""rotortfe: bilinear time finite elements for helicopter rotor blade response and stability.

Re-implements Hamilton's law of varying action in its bilinear form (Peters & Izadpanah;
Kawiecki's rotor-blade paper): Legendre-node shape functions of any order, marching
and imposed-periodicity modes, Floquet stability, and the paper's blade models.
"""

from . import errors
from .systems import LinearSystem, NonlinearSystem
from .basis import nodes, shape_functions
from .element import element_matrices
from .marching import march, MarchResult
from .periodic import periodic, assemble, PeriodicResult
from .floquet import floquet, FloquetResult, stability_boundary
# --- nonlinear (issue 4) ---
# --- speed and scale (issue 5) ---

from . import models, reference

__version__ = "0.1.0"

__all__ = [
    "errors",
    "LinearSystem",
    "NonlinearSystem",
    "nodes",
    "shape_functions",
    "element_matrices",
    "march",
    "MarchResult",
    "periodic",
    "assemble",
    "PeriodicResult",
    "floquet",
    "FloquetResult",
    "stability_boundary",
    "models",
    "reference",
]
