"""Exceptions raised by rotortfe.

Every exception of the package derives from :class:`RotorTFEError`, so
``except rotortfe.errors.RotorTFEError`` catches all of them.  Input errors are
also subclasses of the built-in ``ValueError`` / ``TypeError`` so that generic
code keeps working.
"""

__all__ = [
    "AccuracyWarning",
    "ConvergenceError",
    "InputError",
    "InputTypeError",
    "NoUniquePeriodicSolution",
    "NumericalError",
    "OutsideModelDomain",
    "RotorTFEError",
    "SingularMatrixError",
]


class RotorTFEError(Exception):
    """Base class of every exception raised by rotortfe."""


class InputError(RotorTFEError, ValueError):
    """An argument has a wrong value (out of range, wrong shape, not finite)."""


class OutsideModelDomain(InputError):
    """A model function (``g`` of a NonlinearSystem, or its Jacobian) returned NaN or inf at a state.

    The message names the first such psi, q and q'.  Newton's line search takes a trial state
    there as a failed step (halved), not as the end of the solve: a spring 2q / (1 - q^2),
    singular at |q| = 1, raised at a trial state while the orbit stays below |q| = 0.11.
    """


class InputTypeError(RotorTFEError, TypeError):
    """An argument has a wrong type (e.g. a float where an integer count is needed)."""


class NumericalError(RotorTFEError, ArithmeticError):
    """A numerical procedure failed; the message carries the diagnostic value."""


class NoUniquePeriodicSolution(NumericalError):
    """The discrete periodic problem has no unique solution.

    Raised when the reciprocal condition number of ``I - Phi_h`` (the discrete
    transition matrix over one period) falls below the threshold; attribute
    ``rcond`` holds the value found and ``threshold`` the bound.
    """

    def __init__(self, message, rcond=None, threshold=None):
        super().__init__(message)
        self.rcond = rcond
        self.threshold = threshold


class ConvergenceError(NumericalError):
    """An iterative solver (Newton, Levenberg-Marquardt, trim) did not converge.

    Attribute ``residual`` holds the final residual norm.
    """

    def __init__(self, message, residual=None):
        super().__init__(message)
        self.residual = residual


class SingularMatrixError(NumericalError):
    """A matrix that must be invertible (an element matrix, M) is singular."""


class AccuracyWarning(RuntimeWarning):
    """A result was returned, but part of it is not determined to working precision.

    E.g. Floquet multipliers so far below the largest that roundoff swamps them
    (:func:`rotortfe.floquet.floquet_decomposition`), or a periodic response whose mesh
    puts a multiplier near 1 without resolving its distance from 1
    (:func:`rotortfe.periodic.check_resonance`).
    """
