"""The paper's Tables 1 and 2 and det(I - Phi) for Eq. (49).

Criteria (issue 2): "5 significant digits" = relative difference < 5e-5, for
every entry whose printed error is >= 1e-6 %; entries between 1e-8 % and 1e-6 %
within 5 % (there the paper's own RK reference, ~2e-10 %, and roundoff show);
entries printed below 1e-8 %: ours <= 1e-8 % against the spectral reference.
Table 1 (NT, NS) = (2, 2) is excluded: the paper's marching did not converge
there (its value, 1.13888e4 %, differs from its own Table 2, 1.09828e4 %, for
the same discrete periodic solution).
"""

import numpy as np
import pytest

import rotortfe as rt
from rotortfe.studies import convergence as cv

PAPER = cv.paper_tables()


@pytest.fixture(scope="module")
def exact():
    return cv.exact_end_state(reference="fourier")


def check_table(rows, paper_rows, skip=()):
    ours = {(r["NT"], r["NS"]): r for r in rows}
    checked = 0
    for p in paper_rows:
        key = (p["NT"], p["NS"])
        if key in skip:
            continue
        r = ours[key]
        for k in ("displacement_error_percent", "velocity_error_percent"):
            printed, mine = p[k], r[k]
            if printed >= 1e-6:
                assert abs(mine / printed - 1) < 5e-5, (key, k, mine, printed)
            elif printed >= 1e-8:
                assert abs(mine / printed - 1) < 0.05, (key, k, mine, printed)
            else:
                assert mine <= 1e-8, (key, k, mine)
            checked += 1
    return checked


def test_table2_imposed_periodicity(exact):
    rows = cv.convergence_table("periodic", repeats=1, exact=exact)
    assert check_table(rows, PAPER["table2_imposed_periodicity"]) == 40


def test_table1_marching(exact):
    rows = cv.convergence_table("marching", repeats=1, exact=exact)
    assert check_table(rows, PAPER["table1_marching"], skip={(2, 2)}) == 38
    # the excluded entry: our marching from rest with the paper's stopping rule
    # stops before the fixed point too, but the imposed-periodicity value is the fixed point
    r22 = [r for r in rows if (r["NT"], r["NS"]) == (2, 2)][0]
    assert r22["displacement_error_percent"] > 1e4


def test_ivp_reference_floor_is_the_papers_floor(exact):
    """The paper's error floor (~1e-10 %) is the accuracy of an RK reference, not of the method."""
    ivp = cv.exact_end_state(reference="ivp")
    rel = np.abs(ivp - exact) / np.abs(exact)
    assert np.all(100 * rel < 1e-8)


def test_det_I_minus_Phi():
    """Ours and the reference's agree to 1e-12; the paper's printed value to 6 digits only.

    The paper prints 0.754002004861831665 (18 digits, more than double precision
    holds).  Both our bilinear Phi_h at (8, 16) and solve_ivp (DOP853, rtol 1e-13)
    give 0.7539994430095: they agree to 12 digits, and the paper's value differs
    from both by 2.6e-6 relative, far more than any integration error of its
    RK reference (1e-13): its Phi was evidently computed from slightly
    different data or a coarser integration; digits "0.75400" (rounded) agree.
    """
    s = rt.models.flapping()
    ours = rt.periodic(s, 8, 16).det_I_minus_Phi
    ref = np.linalg.det(np.eye(2) - rt.reference.transition_matrix_ivp(s))
    paper = float(PAPER["paper_det_I_minus_Phi"])
    assert abs(ours - ref) < 1e-12
    assert abs(ours - paper) / paper < 5e-6
    assert round(ours, 5) == round(paper, 5)
