"""periodic(NonlinearSystem, tol=...): error control of nonlinear periodic solutions (rotortfe.adaptive_nonlinear)."""

import pickle
import warnings

import numpy as np
import pytest

import rotortfe as rt
from rotortfe import adaptive_nonlinear
from rotortfe.adaptive_nonlinear import AdaptiveNonlinearPeriodicResult, error_system
from rotortfe.errors import AccuracyWarning, InputError, InputTypeError
from rotortfe.models.synthetic import random_system
from rotortfe.nonlinear import NonlinearPeriodicResult
from rotortfe.reference import periodic_error
from rotortfe.reference_nonlinear import periodic_shooting


def duffing(q, qd, psi):
    return 0.1 * qd + q + 0.5 * q**3 - 0.4 * np.cos(psi)[:, None]


def pendulum(q, qd, psi):
    return 0.3 * qd + 2.0 * np.sin(q) - 0.8 * np.cos(psi)[:, None]


def as_nonlinear(system):
    """A LinearSystem posed as M q'' + g = 0, g = C q' + K q - F (with its exact Jacobian)."""

    def g(q, qd, psi):
        return (np.einsum("nij,nj->ni", system.damping(psi), qd) + np.einsum("nij,nj->ni", system.stiffness(psi), q)
                - system.forcing(psi))

    return rt.NonlinearSystem(system.M, g, lambda q, qd, psi: (system.stiffness(psi), system.damping(psi)))


def reference(system):
    # started from a fine TFE solution and converged to 1e-12: from a coarse guess, shooting's default
    # tolerance (1e-10 on the end-state gap) left the flap-lag reference 6e-11 off
    fine = rt.periodic(system, 16, 24, nq=96, newton_tol=1e-13)
    return periodic_shooting(system, fine, rtol=1e-13, atol=1e-14, tol=1e-12)


@pytest.mark.parametrize(("make", "tol"), [(rt.models.flapping, 1e-4), (rt.models.flapping, 1e-10),
                                           (lambda: random_system(12), 1e-7)])
def test_a_linear_g_is_controlled_as_the_linear_system(make, tol):
    """The error system of a linear g is the linear system itself: the same trials, the same estimates."""
    linear = make()
    a = rt.periodic(linear, tol=tol)
    b = rt.periodic(as_nonlinear(linear), tol=tol)
    assert [t[:2] for t in b.trials] == [t[:2] for t in a.trials]
    # (to the roundoff of q_h: Newton's solution and the direct solve differ by ~1e-16 max|q|)
    np.testing.assert_allclose([t[2] for t in b.trials], [t[2] for t in a.trials], rtol=1e-6, atol=1e-15)
    np.testing.assert_allclose(b.q_nodes, a.q_nodes, rtol=0, atol=1e-12 * np.abs(a.q_nodes).max())


@pytest.mark.parametrize("g", [duffing, pendulum], ids=["duffing", "pendulum"])
@pytest.mark.parametrize("tol", [1e-5, 1e-9])
def test_smooth_nonlinear_systems_meet_tol(g, tol):
    s = rt.NonlinearSystem(1.0, g)
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccuracyWarning)  # a smooth g: nothing to warn about
        r = rt.periodic(s, tol=tol)
    assert isinstance(r, AdaptiveNonlinearPeriodicResult) and isinstance(r, NonlinearPeriodicResult)
    true = periodic_error(r, reference(s))
    assert true <= tol, (true, r.error_estimate, r.trials)
    assert true <= 10 * r.error_estimate  # an estimate, not a wild bound
    assert r.error_estimate <= tol and (r.nt, r.ns) == r.trials[-1][:2]
    # g is smooth: its Gauss rule needs no check, and the cost is that of the trials alone
    assert r.quadrature_checks == ()
    assert r.cost == sum(nt * ns * s.nd for nt, ns, _ in r.trials)
    assert len(r.trials) > 1 and r.start == "previous trial"  # the last trial started from the one before


def test_the_flap_lag_blade_meets_tol_through_the_quadrature_check(monkeypatch):
    """Its blade-element loads are not smooth in psi (reverse flow), so the Gauss rule of NQ = NS
    points misintegrates g by more than the bubble estimate sees: at mu = 0.35, tol = 1e-9, the
    estimate alone accepted (2, 20) with a true error of 1.3e-9."""
    s = rt.models.flap_lag(mu=0.35, inflow=0.05, theta0=0.25)
    ref = reference(s)
    tol = 1e-9
    with pytest.warns(AccuracyWarning, match="missed features of g"):
        r = rt.periodic(s, tol=tol)
    assert periodic_error(r, ref) <= tol, (periodic_error(r, ref), r.trials, r.quadrature_checks)
    assert r.quadrature_checks and r.cost == (sum(nt * ns * 2 for nt, ns, _ in r.trials)
                                              + sum(nt * ns * 2 for nt, ns, _, _ in r.quadrature_checks))
    assert r.nq > r.ns  # a check found NQ = NS too coarse: the later trials took twice the points
    # without the check, the estimate accepts a mesh that misses tol
    monkeypatch.setattr(adaptive_nonlinear, "_rule_resolves", lambda *args: True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AccuracyWarning)
        unchecked = rt.periodic(s, tol=tol)
    assert periodic_error(unchecked, ref) > tol


def test_a_pulse_narrower_than_the_elements_is_warned_about():
    """A limit (module docstring): the search raises the Gauss points, not the elements, and the
    estimate of (3, 22) stays optimistic for a stiffness pulse 0.03 wide; the user is told."""
    pulse = lambda psi: np.exp(-((np.mod(psi, 2 * np.pi) - 2.0) / 0.03) ** 2)  # noqa: E731
    s = rt.NonlinearSystem(1.0, lambda q, qd, psi: 0.1 * qd + (2.0 + 20.0 * pulse(psi))[:, None] * q + 0.1 * q**3
                           - np.cos(psi)[:, None])
    with pytest.warns(AccuracyWarning, match="narrower than the elements"):
        r = rt.periodic(s, tol=1e-4)
    assert any(2 * c[3] > 1e-4 for c in r.quadrature_checks)


def test_error_system_has_the_nonlinear_residual():
    """q_h is the discrete solution of its error system on its own mesh (module docstring)."""
    s = rt.NonlinearSystem(1.0, duffing)
    r = rt.periodic(s, 3, 9)
    linear = error_system(s, r)
    again = rt.periodic(linear, 3, 9)
    np.testing.assert_allclose(again.element_nodes, r.element_nodes, rtol=0, atol=1e-11 * np.abs(r.q_nodes).max())
    with pytest.raises(InputTypeError, match="NonlinearSystem"):
        error_system(rt.models.flapping(), r)
    with pytest.raises(InputTypeError, match="NonlinearPeriodicResult"):
        error_system(s, rt.periodic(rt.models.flapping(), 2, 6))


def test_bad_arguments_with_tol():
    s = rt.NonlinearSystem(1.0, duffing)
    with pytest.raises(InputError, match="not both"):
        rt.periodic(s, 4, 8, tol=1e-6)
    with pytest.raises(InputTypeError, match="allowed"):
        rt.periodic(s, tol=1e-6, revolutions=3)
    with pytest.raises(InputError, match="newton_tol"):
        rt.periodic(s, tol=1e-6, newton_tol=1e-7)
    with pytest.raises(InputError, match="`tol` must be >= 1e-11"):
        rt.periodic(s, tol=1e-13)
    # checked before any trial (nq = 0 was taken as "the default", rcond_min = NaN silently)
    for kwargs, match in (({"nq": 0}, "`nq` must be >= 23 with `tol`"), ({"rcond_min": float("nan")}, "rcond_min"),
                          ({"rcond_min": 2.0}, "`rcond_min` must be <= 1"), ({"method": "lu"}, "`method`")):
        with pytest.raises(InputError, match=match):
            rt.periodic(s, tol=1e-6, **kwargs)


def test_options_reach_the_solver_and_the_result_pickles():
    s = rt.NonlinearSystem(1.0, duffing)
    guess = rt.periodic(s, 4, 8)
    r = rt.periodic(s, tol=1e-6, solver="lm", x0=guess, nt_max=8)
    assert r.solver == "lm" and r.nt <= 8
    back = pickle.loads(pickle.dumps(r))
    np.testing.assert_array_equal(back.q_nodes, r.q_nodes)
    assert back.trials == r.trials and back.cost == r.cost


def test_a_system_without_a_periodic_solution_raises():
    """Undamped resonance: no periodic solution; the pilot's solve says so."""
    s = rt.NonlinearSystem(1.0, lambda q, qd, psi: q - np.cos(psi)[:, None])
    with pytest.raises(rt.errors.RotorTFEError):
        rt.periodic(s, tol=1e-6)


def test_a_pilot_with_no_reachable_solution_is_refined_not_the_end():
    # a strongly forced van der Pol oscillator: the pilot (1, 7) has no solution Newton reaches (its
    # march diverges), while (2, 8) and every finer mesh converge; periodic(tol=) raised the pilot's error
    vdp = rt.NonlinearSystem(np.eye(1), lambda q, v, p: -(1 - q**2) * v + q - 2 * np.cos(p)[:, None])
    reference = rt.periodic(vdp, 64, 16)
    for tol in (1e-4, 1e-6):
        sol = rt.periodic(vdp, tol=tol)
        assert sol.trials[0][:2] == (1, 7) and np.isinf(sol.trials[0][2])
        assert rt.reference.periodic_error(sol, reference) <= tol
        assert sol.cost >= 7 + sum(nt * ns for nt, ns, _ in sol.trials[1:])  # (the failed trial counts)


def test_a_search_that_finds_no_solution_names_the_meshes_it_tried():
    undamped = rt.NonlinearSystem(np.eye(1), lambda q, v, p: q - np.cos(p)[:, None])  # resonant: none exists
    with pytest.raises(rt.errors.ConvergenceError, match=r"no solution found on the trial meshes \(NT, NS\) = "
                                                          r"\(1, 7\), \(2, 7\), \(4, 7\); the last one's error"):
        rt.periodic(undamped, tol=1e-6)


def test_the_start_of_the_returned_trial_says_previous_trial_not_x0():
    """An outside review: periodic(NonlinearSystem, tol=1e-6).start was 'x0' (documented as the caller's
    guess) though no x0 was given: the trials after the first start from the one before."""
    s = rt.NonlinearSystem(1.0, duffing)
    r = rt.periodic(s, tol=1e-6)
    assert len(r.trials) > 1 and r.start == "previous trial"
    one = rt.periodic(s, tol=1e-6, x0=rt.periodic(s, 4, 8))
    assert one.start in ("x0", "previous trial")  # the caller's guess is 'x0' where it started the returned trial
    assert rt.periodic(s, 4, 8).start != "previous trial"  # fixed meshes as before
