"""Convergence study of the paper (Tables 1 and 2) for Eq. (49).

"error %" is 100 |x_h - x| / |x| at psi = 2 pi, separately for beta and beta'
(the paper's definition); x is the "exact" periodic solution.  Rows are dicts
whose keys mirror ``tables.json`` of the paper's transcription:
``NT, NS, cpu_time_s, displacement_error_percent, velocity_error_percent``.
"""

import json
import time
import warnings
from contextlib import contextmanager
from importlib import resources

import numpy as np

from .. import _validate
from ..errors import AccuracyWarning, InputError, InputTypeError
from ..marching import march
from ..models.flapping import flapping
from ..periodic import periodic

__all__ = [
    "PAPER_NSS",
    "PAPER_NTS",
    "compare_with_paper",
    "convergence_table",
    "exact_end_state",
    "h_versus_p",
    "paper_march",
    "tables",
    "paper_tables",
]

PAPER_NTS = (2, 4, 6, 8)
PAPER_NSS = (2, 4, 8, 12, 16)
_MODES = ("marching", "periodic")
_REFERENCES = ("fourier", "ivp")


def paper_tables():
    """The paper's Tables 1 and 2 and printed det(I - Phi) (a dict, as transcribed)."""
    text = resources.files("rotortfe").joinpath("data/paper_tables.json").read_text()
    return json.loads(text)


def exact_end_state(system=None, reference="fourier"):
    """Periodic state (beta(2pi), beta'(2pi)) of ``system`` (default: Eq. 49, paper's values).

    reference='fourier': spectral Fourier collocation (error < 1e-13 relative);
    reference='ivp': solve_ivp DOP853 with rtol 1e-13 and Eq. (50), the paper's
    kind of reference (error ~1e-12 relative, see :mod:`rotortfe.reference`).
    """
    from .. import reference as ref

    _validate.choice(reference, "reference", _REFERENCES)
    system = flapping() if system is None else system
    if reference == "fourier":
        r = ref.fourier_periodic(system)
    else:
        r = ref.periodic_ivp(system)
    return np.concatenate([np.atleast_1d(r.q0), np.atleast_1d(r.qdot0)])


#: The AccuracyWarnings that a mesh cannot follow the data (rotortfe.periodic.check_data_resolution), the
#: fastest oscillation (rotortfe.floquet.check_oscillation) or a fast-decaying mode of a stable result
#: (rotortfe.floquet.check_damped_modes), which :func:`measured_meshes` leaves out.
UNRESOLVED_MESH = r"the mesh does not resolve the (data|fastest oscillation|exponent of a fast-decaying mode)"


@contextmanager
def measured_meshes():
    """Leave out the warnings that a mesh cannot follow the data, the oscillation or a fast-decaying mode.

    For studies that solve coarse meshes on purpose and report each one's error (the paper's
    tables, the work-precision diagram, the estimator study): there the warning says what the
    error column shows.  Other warnings pass.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", UNRESOLVED_MESH, AccuracyWarning)
        yield


def paper_march(system, nt, ns, nq=None):
    """The paper's Table 1 procedure: march from rest until beta(2 pi) stops changing (a MarchResult).

    :func:`rotortfe.march` with ``until_periodic=True``, without its warnings that the march stopped
    away from the periodic state and that the elements cannot follow the oscillation (the paper's
    (NT, 2) meshes): reproducing where the paper's rule stops on its meshes is the point here, and
    the tables report the error of each.  Other warnings pass.
    """
    nd = system.nd
    with warnings.catch_warnings(), measured_meshes():
        warnings.filterwarnings("ignore", r"march\(until_periodic=True\) stopped", AccuracyWarning)
        return march(system, np.zeros(nd), np.zeros(nd), nt, ns, nq=nq, until_periodic=True)


def _solve(mode, system, nt, ns, nq):
    if mode == "marching":
        r = paper_march(system, nt, ns, nq)
        return r.q_end, r.qdot_end
    with measured_meshes():  # (the table reports each mesh's error: the paper's coarse meshes are the point)
        r = periodic(system, nt, ns, nq=nq)
    return r.q0, r.qdot0


def convergence_table(
    mode, system=None, nts=PAPER_NTS, nss=PAPER_NSS, *, nq=None, reference="fourier", repeats=5, exact=None, progress=False
):
    """One of the paper's convergence tables for a 1-DOF system.

    Parameters
    ----------
    mode : {'marching', 'periodic'}
        'marching': the paper's Table 1 procedure (march from rest, period after
        period, until beta(2pi) stops changing); 'periodic': Table 2.
    system : LinearSystem, optional
        Default: Eq. (49) with the paper's values.
    nts, nss : sequences of int
        Element counts NT and shape-function counts NS.
    reference : {'fourier', 'ivp'}
        The "exact" solution (see :func:`exact_end_state`); ignored if ``exact`` is given.
    repeats : int
        CPU time per case is the median of this many runs (s).
    progress : bool
        Show a tqdm progress bar over the cases (off in notebooks).

    Returns
    -------
    list of dict
        One row per (NT, NS) with keys NT, NS, cpu_time_s,
        displacement_error_percent, velocity_error_percent, beta, beta_dot.
    """
    _validate.choice(mode, "mode", _MODES)
    repeats = _validate.count(repeats, "repeats", minimum=1)
    system = flapping() if system is None else system
    if getattr(system, "nd", 1) != 1:
        # the paper's errors are of beta(2 pi) and beta'(2 pi): the velocity column compared q'
        # of DOF 0 with q of DOF 1 for a 2-DOF system (108.9 % for 5.2 %)
        raise InputError(f"convergence_table is for a 1-DOF system (the paper's Eq. 49), got ND = {system.nd}.")
    counted = {}
    for name, counts in (("nts", nts), ("nss", nss)):
        if isinstance(counts, (str, bytes)) or not hasattr(counts, "__iter__"):
            raise InputTypeError(f"`{name}` must be a sequence of integers, got {counts!r}.")
        counted[name] = list(counts)
        if not counted[name]:  # (an empty table was returned)
            raise InputError(f"`{name}` must hold at least one count, got none.")
    nts, nss = counted["nts"], counted["nss"]
    if exact is None:
        exact = exact_end_state(system, reference)
    exact = _validate.array(exact, "exact", shape=(2,))
    rows = []
    cases = [(nt, ns) for nt in nts for ns in nss]
    if progress:
        from tqdm.auto import tqdm

        cases = tqdm(cases, desc=f"{mode} cases", unit="case")
    for nt, ns in cases:
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            q, qd = _solve(mode, system, nt, ns, nq)
            times.append(time.perf_counter() - t0)
        rows.append(
            {
                "NT": int(nt),
                "NS": int(ns),
                "cpu_time_s": float(np.median(times)),
                "displacement_error_percent": float(100 * abs(q[0] - exact[0]) / abs(exact[0])),
                "velocity_error_percent": float(100 * abs(qd[0] - exact[1]) / abs(exact[1])),
                "beta": float(q[0]),
                "beta_dot": float(qd[0]),
            }
        )
    return rows


def compare_with_paper(rows, table):
    """Pair computed rows with the paper's (``'table1_marching'`` or ``'table2_imposed_periodicity'``).

    Returns a list of dicts with NT, NS, ours and paper's errors and their ratios
    (ours / paper) for displacement and velocity, and the paper's CPU time.
    """
    tables = paper_tables()
    _validate.choice(table, "table", tuple(k for k in tables if k.startswith("table")))
    paper = {(r["NT"], r["NS"]): r for r in tables[table]}
    out = []
    for r in rows:
        p = paper.get((r["NT"], r["NS"]))
        if p is None:
            continue
        out.append(
            {
                "NT": r["NT"],
                "NS": r["NS"],
                "displacement_error_percent": r["displacement_error_percent"],
                "paper_displacement_error_percent": p["displacement_error_percent"],
                "displacement_ratio": r["displacement_error_percent"] / p["displacement_error_percent"],
                "velocity_error_percent": r["velocity_error_percent"],
                "paper_velocity_error_percent": p["velocity_error_percent"],
                "velocity_ratio": r["velocity_error_percent"] / p["velocity_error_percent"],
                "cpu_time_s": r["cpu_time_s"],
                "paper_cpu_time_s": p["cpu_time_s"],
            }
        )
    return out


def h_versus_p(total_nodes=32, system=None, mode="periodic", reference="fourier", repeats=5):
    """The paper's h-versus-p comparison: every (NT, NS) with NT * NS = ``total_nodes``.

    Returns the rows of :func:`convergence_table` for those pairs (NS >= 2).
    """
    total_nodes = _validate.count(total_nodes, "total_nodes", minimum=2)
    pairs = [(nt, total_nodes // nt) for nt in range(1, total_nodes + 1) if total_nodes % nt == 0 and total_nodes // nt >= 2]
    rows = []
    for nt, ns in pairs:
        rows += convergence_table(mode, system, (nt,), (ns,), reference=reference, repeats=repeats)
    return rows


def tables(system=None, *, reference="fourier", repeats=5, progress=False):
    """Both of the paper's tables recomputed: a dict with the layout of ``tables.json``.

    Keys ``table1_marching`` and ``table2_imposed_periodicity`` (rows of
    :func:`convergence_table`) and ``det_I_minus_Phi`` (ours at NT = 8, NS = 16).
    """
    system = flapping() if system is None else system
    exact = exact_end_state(system, reference)
    return {
        "table1_marching": convergence_table("marching", system, reference=reference, repeats=repeats, exact=exact, progress=progress),
        "table2_imposed_periodicity": convergence_table(
            "periodic", system, reference=reference, repeats=repeats, exact=exact, progress=progress
        ),
        "det_I_minus_Phi": periodic(system, 8, 16).det_I_minus_Phi,
    }
