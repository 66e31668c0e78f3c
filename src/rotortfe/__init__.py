"""rotortfe: bilinear time finite elements for helicopter rotor blade response and stability.

Re-implements Hamilton's law of varying action in its bilinear form (Peters & Izadpanah;
Kawiecki's rotor-blade paper): Legendre-node shape functions of any order, marching
and imposed-periodicity modes, Floquet stability, and the paper's blade models.
"""

from . import errors, estimate, models, reference
from .basis import nodes, shape_functions
from .element import element_matrices
from .floquet import FloquetResult, floquet, stability_boundary
from .marching import MarchResult, march
from .periodic import PeriodicResult, assemble, periodic
from .systems import LinearSystem, NonlinearSystem

# --- nonlinear (issue 4) ---
from .nonlinear import NonlinearMarchResult, NonlinearPeriodicResult, linearize
# --- speed and scale (issue 5) ---
from .sweep import Record, sweep  # rotortfe.sweep is the function; the module: sys.modules["rotortfe.sweep"]

__version__ = "0.1.0"


# imported on first use, so that `import rotortfe` stays lean (rt.reference_nonlinear, which the
# docstrings name, raised AttributeError until something had imported it)
_LAZY = ("adaptive", "studies", "reference_nonlinear")


def __getattr__(name):
    # rt.studies (the notebooks' data layer) and rt.adaptive (error control, which
    # periodic(tol=) imports when asked) on first use; a newcomer's rt.adaptive raised
    # AttributeError until something had imported it
    if name in _LAZY:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    # tab completion and dir(rt) list the lazy subpackages too
    return sorted(set(globals()) | set(_LAZY))

__all__ = [
    "FloquetResult",
    "LinearSystem",
    "MarchResult",
    "NonlinearSystem",
    "PeriodicResult",
    "assemble",
    "element_matrices",
    "errors",
    "estimate",
    "floquet",
    "march",
    "linearize",
    "NonlinearPeriodicResult",
    "NonlinearMarchResult",
    "sweep",
    "Record",
    "models",
    "nodes",
    "periodic",
    "reference",
    "shape_functions",
    "stability_boundary",
]
