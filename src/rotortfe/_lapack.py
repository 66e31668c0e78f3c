"""LAPACK's band LU (dgbtrf, dgbtrs) called without holding the GIL.

scipy's f2py wrappers of ``gbsv``/``gbtrf``/``gbtrs`` keep the GIL for the whole call
(``getrf``/``getrs`` and numpy's batched ``solve`` release it): measured on 2 cores,
two threads each solving a 1200-square band with 201 right-hand sides took 1.00-1.03x
the time of one thread doing both, so the element chunks that
:func:`rotortfe.marching.transfer_chunked` hands to its worker threads were condensed
one after the other.  The same Fortran routines are reached here through the function
pointers that ``scipy.linalg.cython_lapack`` exports (the route numba takes), called by
``ctypes``, which releases the GIL for the duration of a foreign call.  The routines and
their results are LAPACK's own (bit-identical to scipy's ``gbsv``, which is gbtrf then
gbtrs).

The pointers are bound only when every capsule's C signature is the one written below
(scipy's LP64 ``int``); otherwise, or without ``cython_lapack``, the f2py wrappers are
used and only the parallel speed-up is lost (:data:`RELEASES_GIL` says which).
"""

import ctypes

import numpy as np

from .errors import NumericalError

_D = "__pyx_t_5scipy_6linalg_13cython_lapack_d *"
#: The C signatures the pointers are bound to (as the capsules name them).
_SIGNATURES = {
    "dgbtrf": f"void (int *, int *, int *, int *, {_D}, int *, int *, int *)",
    "dgbtrs": f"void (char *, int *, int *, int *, int *, {_D}, int *, int *, {_D}, int *, int *)",
}


def _bind():
    """ctypes functions for the routines of _SIGNATURES, or None when any does not match."""
    try:
        from scipy.linalg import cython_lapack

        capi = cython_lapack.__pyx_capi__
        # private prototypes: setting restype on ctypes.pythonapi's own attributes would change them for everyone
        get_name = ctypes.PYFUNCTYPE(ctypes.c_char_p, ctypes.py_object)(("PyCapsule_GetName", ctypes.pythonapi))
        get_pointer = ctypes.PYFUNCTYPE(ctypes.c_void_p, ctypes.py_object, ctypes.c_char_p)(
            ("PyCapsule_GetPointer", ctypes.pythonapi))
    except (ImportError, AttributeError):
        return None
    if ctypes.sizeof(ctypes.c_int) != 4:
        return None
    bound = {}
    for name, signature in _SIGNATURES.items():
        capsule = capi.get(name)
        if capsule is None:
            return None
        capsule_name = get_name(capsule)
        if capsule_name is None or capsule_name.decode() != signature:
            return None
        nargs = signature.count("*")
        bound[name] = ctypes.CFUNCTYPE(None, *([ctypes.c_void_p] * nargs))(get_pointer(capsule, capsule_name))
    return bound


_BOUND = _bind()

#: Whether the band routines run without the GIL (False: scipy's f2py wrappers are used).
RELEASES_GIL = _BOUND is not None


def _int(value):
    return ctypes.byref(ctypes.c_int(int(value)))


def _check_band(ab, kl, ku, name):
    if not (isinstance(ab, np.ndarray) and ab.dtype == np.float64 and ab.ndim == 2 and ab.flags.f_contiguous):
        raise TypeError(f"`{name}` must be a Fortran-ordered float64 matrix (LDAB, N).")
    if ab.shape[0] < 2 * kl + ku + 1:
        raise ValueError(f"`{name}` has {ab.shape[0]} rows; LAPACK's band LU needs 2 kl + ku + 1 = {2 * kl + ku + 1}.")


def gbtrf(ab, kl, ku):
    """Band LU with partial pivoting (LAPACK dgbtrf), in place.

    Parameters
    ----------
    ab : ndarray, shape (2 kl + ku + 1, N), float64, Fortran-ordered
        The band in LAPACK's storage (``ab[kl + ku + i - j, j] = A[i, j]``, the first kl rows
        workspace); overwritten by the factors.
    kl, ku : int
        Sub- and superdiagonals.

    Returns
    -------
    lu : ndarray
        ``ab`` itself, holding the factors.
    piv : ndarray of int32, shape (N,)
        LAPACK's 1-based row interchanges (for :func:`gbtrs` of this module only).
    info : int
        0, or k > 0 when U[k-1, k-1] is exactly zero (the factors are then singular).
    """
    _check_band(ab, kl, ku, "ab")
    n = ab.shape[1]
    if _BOUND is None:
        from scipy.linalg.lapack import dgbtrf

        lu, piv, info = dgbtrf(ab, kl, ku, overwrite_ab=True)
        return lu, (piv + 1).astype(np.intc), int(info)
    piv = np.empty(n, dtype=np.intc)
    info = ctypes.c_int(0)
    _BOUND["dgbtrf"](_int(n), _int(n), _int(kl), _int(ku), ab.ctypes.data, _int(ab.shape[0]), piv.ctypes.data,
                     ctypes.byref(info))
    return ab, piv, info.value


def gbtrs(lu, kl, ku, b, piv, transpose=False):
    """Solve A x = b (or A^T x = b) with the factors of :func:`gbtrf`, in place (LAPACK dgbtrs).

    Parameters
    ----------
    lu, piv : the factors and interchanges from :func:`gbtrf`
    kl, ku : int
    b : ndarray, shape (N, NRHS), float64, Fortran-ordered
        Right-hand sides; overwritten by the solution.
    transpose : bool
        Solve with A^T.

    Returns
    -------
    ndarray
        ``b`` itself, holding the solution.
    """
    _check_band(lu, kl, ku, "lu")
    n = lu.shape[1]
    if not (isinstance(b, np.ndarray) and b.dtype == np.float64 and b.ndim == 2 and b.flags.f_contiguous
            and b.shape[0] == n):
        raise TypeError(f"`b` must be a Fortran-ordered float64 matrix with {n} rows.")
    if not (isinstance(piv, np.ndarray) and piv.dtype == np.intc and piv.shape == (n,)):
        raise TypeError("`piv` must be the int32 interchanges of gbtrf.")
    if _BOUND is None:
        from scipy.linalg.lapack import dgbtrs

        x, info = dgbtrs(lu, kl, ku, b, piv - 1, trans=int(transpose), overwrite_b=True)
        b[...] = x  # (f2py returns b itself for a Fortran-ordered b with overwrite_b; made sure here)
    else:
        info = ctypes.c_int(0)
        _BOUND["dgbtrs"](b"T" if transpose else b"N", _int(n), _int(kl), _int(ku), _int(b.shape[1]), lu.ctypes.data,
                         _int(lu.shape[0]), piv.ctypes.data, b.ctypes.data, _int(n), ctypes.byref(info))
        info = info.value
    if info != 0:
        raise NumericalError(f"dgbtrs rejected its argument {-int(info)} (info = {int(info)}).")
    return b
