"""Trim of the flap-lag rotor: moment and propulsive methods."""

import numpy as np
import pytest

from rotortfe import reference_nonlinear as rn
from rotortfe.errors import ConvergenceError, InputError, InputTypeError
from rotortfe.models import trim
from rotortfe.models.trim import harmonics, moment_trim_inflow, rotor_loads


@pytest.fixture(scope="module")
def moment_04():
    return trim(0.4, 0.7, "moment", backend="tfe", nt=12, ns=10)


def test_moment_trim_inflow_and_tilt_follow_the_definition():
    lam, alpha = moment_trim_inflow(0.3, 0.005, 0.01)
    assert np.tan(alpha) == pytest.approx(0.5 * 0.01 * 0.09 / 0.005, rel=1e-14)
    assert lam == pytest.approx(0.3 * np.tan(alpha) + 0.005 / (2 * np.sqrt(0.09 + lam**2)), rel=1e-13)
    lam0, alpha0 = moment_trim_inflow(0.0, 0.005, 0.01)
    assert lam0 == pytest.approx(np.sqrt(0.005 / 2), rel=1e-13) and alpha0 == 0.0


def test_moment_trim_meets_its_targets_on_an_independent_shooting_solution(moment_04):
    tr = moment_04
    assert tr.backend == "tfe"
    # re-solve the trimmed system with the solve_ivp reference and recheck the targets
    sh = rn.periodic_shooting(tr.system, guess=np.concatenate([tr.solution.q0, tr.solution.qdot0]))
    loads = rotor_loads(tr.system.g.__self__, sh.q, sh.qdot)
    h0, hc, hs = harmonics(sh.q)
    assert loads["CT"] == pytest.approx(0.1, abs=1e-8)
    assert abs(hc[0]) < 1e-8 and abs(hs[0]) < 1e-8
    assert tr.beta0 == pytest.approx(h0[0], abs=1e-8)
    assert tr.inflow == pytest.approx(moment_trim_inflow(0.4, 0.005, 0.01)[0], rel=1e-14)
    # drag lags the blade back (corrected sign of M_zeta)
    assert tr.zeta0 < 0


def test_backends_agree(moment_04):
    other = trim(0.4, 0.7, "moment", backend="fourier", n_fourier=255)
    assert np.max(np.abs(np.subtract(other.controls, moment_04.controls))) < 1e-7


def test_propulsive_trim_solves_the_force_and_moment_balance():
    mu, sigma, cw_sigma, fa, h = 0.3, 0.05, 0.1, 0.01, 0.2
    tr = trim(mu, 1.4, "propulsive", solidity=sigma, ct_sigma=cw_sigma, f_over_a=fa, hub_height=h, nt=8, ns=8)
    loads = rotor_loads(tr.system.g.__self__, tr.solution.q, tr.solution.qdot)
    ct, ch, cy = (sigma * loads[k] for k in ("CT", "CH", "CY"))
    cw, a, phi = sigma * cw_sigma, tr.alpha, tr.phi_s
    drag = 0.5 * fa * mu**2 / np.cos(a) ** 2
    # vertical and horizontal balance in level-flight axes: the rotor force balances weight and drag
    force_hub = np.array([ch, cy, ct])
    x_h = np.array([np.cos(a), np.sin(a) * np.sin(phi), np.sin(a) * np.cos(phi)])
    y_h = np.array([0.0, np.cos(phi), -np.sin(phi)])
    z_h = np.array([-np.sin(a), np.cos(a) * np.sin(phi), np.cos(a) * np.cos(phi)])
    force_level = force_hub[0] * x_h + force_hub[1] * y_h + force_hub[2] * z_h
    assert np.allclose(force_level, [-drag, 0.0, cw], atol=1e-11)
    # pitch and roll about the c.g. (hub h above it)
    assert h * ch + sigma * loads["CMy"] == pytest.approx(0.0, abs=1e-11)
    assert -h * cy + sigma * loads["CMx"] == pytest.approx(0.0, abs=1e-11)
    assert tr.inflow == pytest.approx(mu * np.tan(a) + ct / (2 * np.sqrt(mu**2 + tr.inflow**2)), abs=1e-11)
    assert a > 0  # the shaft tilts forward to propel the helicopter


@pytest.mark.parametrize("backend", ["fourier", "tfe"])
def test_propulsive_trim_in_hover_is_axisymmetric(backend):
    tr = trim(0.0, 0.7, "propulsive", backend=backend, n_fourier=15)
    assert abs(tr.alpha) < 1e-12 and abs(tr.phi_s) < 1e-12
    assert abs(tr.theta1c) < 1e-12 and abs(tr.theta1s) < 1e-12
    assert tr.inflow == pytest.approx(np.sqrt(0.005 / 2), rel=1e-10)


def test_nonconvergence_raises_with_the_residual_and_mu():
    with pytest.raises(ConvergenceError, match="mu = 0.35") as exc:
        trim(0.35, 1.4, "moment", backend="fourier", max_iter=2)
    assert exc.value.residual > 1e-10


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"mu": -0.1}, "mu"),
        ({"method": "wind"}, "method"),
        ({"backend": "magic"}, "backend"),
        ({"solidity": 0.0}, "solidity"),
        ({"ct_sigma": -0.1}, "ct_sigma"),
        ({"gamma": 0.0}, "gamma"),
        ({"nu_zeta": -1.0}, "nu_zeta"),
        ({"nu_zeta": 0.0}, "nu_zeta"),  # (no lag stiffness: zeta0 = 18.5 rad came back at mu = 0.2)
        ({"f_over_a": np.nan}, "f_over_a"),
        ({"tol": 1.0}, "tol"),  # (accepted the start: 0 iterations, C_T/sigma 0.061 for 0.1)
        ({"method": "moment", "hub_height": 0.3}, "hub_height"),  # (ignored without a word)
        ({"method": "moment", "x_cg": 0.01}, "x_cg"),
    ],
)
def test_bad_input_raises_naming_the_argument(kwargs, name):
    args = dict(mu=0.2)
    args.update(kwargs)
    with pytest.raises(InputError, match=f"`{name}`"):
        trim(**args)


def test_trim_stops_at_the_first_residual_below_tol():
    """hybr's own test is on the step; solving on in the Newton noise once tol is met only costs solves."""
    tr = trim(0.3, 1.4, "propulsive", backend="tfe")
    assert tr.residual <= 1e-10
    # after the moment trim's start: 3 periodic solves of its own here (30 before the stop)
    assert tr.iterations <= 6, tr.iterations
    loose = trim(0.3, 1.4, "propulsive", backend="tfe", tol=1e-6)
    assert 1e-10 < loose.residual <= 1e-6 and loose.iterations < tr.iterations


def test_finite_element_trim_converges_tightly_with_its_first_order_jacobian():
    """The derivative columns are first-order solutions (nearby_periodic): free of Newton noise, tol 1e-12 is met."""
    tight = trim(0.2, 0.7, "moment", backend="tfe", tol=1e-12)
    assert tight.residual <= 1e-12 and tight.iterations <= 8, (tight.residual, tight.iterations)
    fourier = trim(0.2, 0.7, "moment", backend="fourier", n_fourier=127, tol=1e-12)
    assert np.max(np.abs(np.subtract(tight.controls, fourier.controls))) < 1e-6


@pytest.mark.parametrize("method", ["propulsive", "moment"])
def test_a_nearby_trim_starts_the_next_one(method):
    previous = trim(0.25, 0.7, method, backend="tfe")
    alone = trim(0.3, 0.7, method, backend="tfe")
    continued = trim(0.3, 0.7, method, backend="tfe", start=previous)
    assert continued.residual <= 1e-10
    assert np.max(np.abs(np.subtract(continued.controls, alone.controls))) < 1e-8
    assert continued.inflow == pytest.approx(alone.inflow, abs=1e-10)
    assert continued.alpha == pytest.approx(alone.alpha, abs=1e-8)
    if method == "propulsive":  # no moment trim first
        moment = trim(0.3, 0.7, "moment", backend="tfe", tol=1e-8)
        assert continued.iterations < alone.iterations + moment.iterations
    # a start from another backend gives its controls only
    other = trim(0.3, 0.7, method, backend="fourier", start=previous)
    assert np.max(np.abs(np.subtract(other.controls, alone.controls))) < 1e-6


def test_start_must_be_a_trim():
    with pytest.raises(InputTypeError, match="`start` must be a Trim"):
        trim(0.2, start={"theta0": 0.1})


def test_the_trim_predicts_each_newton_start_from_the_solution_sensitivities():
    """The first-order prediction from the derivative columns starts Newton closer than the last solution."""
    from rotortfe import periodic
    from rotortfe.models import flap_lag
    from rotortfe.models.trim import _Periodic
    from rotortfe.nonlinear import nearby_periodic

    solve = _Periodic("tfe", 8, 8, 63)
    c0 = (0.2, 0.01, -0.05, 0.03)  # theta0, theta1c, theta1s, inflow
    s0 = flap_lag(0.3, c0[3], *c0[:3])
    sol0 = solve(s0, c0)
    steps = [1.5e-8] * 4
    systems = [flap_lag(0.3, c[3], *c[:3]) for c in (np.add(c0, h * e) for h, e in zip(steps, np.eye(4)))]
    solve.set_sensitivities(sol0, nearby_periodic(s0, sol0, systems), range(4), steps)
    c1 = (0.21, 0.015, -0.055, 0.031)
    s1 = flap_lag(0.3, c1[3], *c1[:3])
    exact = periodic(s1, 8, 8)
    predicted = solve._predicted(s1, c1)
    err_predicted = np.abs(predicted.element_nodes - exact.element_nodes).max()
    err_last = np.abs(sol0.element_nodes - exact.element_nodes).max()
    assert err_predicted < 0.05 * err_last, (err_predicted, err_last)
    sol1 = solve(s1, c1)
    assert np.abs(sol1.element_nodes - exact.element_nodes).max() < 1e-11
    assert sol1.iterations < periodic(s1, 8, 8, x0=sol0).iterations


@pytest.mark.parametrize("backend", ["tfe", "fourier"])
def test_rotor_loads_average_converges_across_the_reverse_flow_kinks(backend):
    """The reverse-flow region enters and leaves the blade root twice a revolution: a kink in
    the loads.  The uniform trapezoid rule was third order across it (C_T/sigma 2.6e-7 off
    with 64 points at mu = 0.5, controls 1e-7 to 1.3e-6 off a trim that met 1e-10); split at
    the crossings (and the element ends) the average converges spectrally."""
    tr = trim(0.5, 1.4, "moment", backend=backend)
    model = tr.system.g.__self__
    loads = [rotor_loads(model, tr.solution.q, tr.solution.qdot, n=n) for n in (64, 1024)]
    for key in ("CT", "CH", "CY", "CMx", "CMy"):
        assert loads[0][key] == pytest.approx(loads[1][key], abs=1e-10), key


def test_trim_needs_a_lift_slope():
    with pytest.raises(InputError, match="`c1`"):
        trim(0.2, 1.4, "moment", c1=0.0)


def test_a_trial_step_without_a_periodic_solution_is_shortened_not_fatal():
    """gamma = 15, nu_zeta = 0.3, mu = 0.5 from linear theory: hybr's first step (theta0 0.22 -> 0.44 rad)
    reaches controls where no periodic solution is found; the trim used to end there with a
    ConvergenceError although continuation along mu reaches the trim."""
    direct = trim(0.5, 0.3, "propulsive", gamma=15.0)
    previous = None
    for mu in (0.3, 0.35, 0.4, 0.45, 0.5):
        previous = trim(mu, 0.3, "propulsive", gamma=15.0, start=previous)
    np.testing.assert_allclose(direct.controls, previous.controls, atol=1e-8)
    assert direct.residual <= 1e-10


def test_trim_failures_advise_the_arguments_trim_has():
    with pytest.raises(ConvergenceError, match=r"`start=`") as info:
        trim(0.3, 1.4, max_iter=3)
    assert "`x0`" not in str(info.value)  # the periodic solver's argument, not trim()'s
    with pytest.raises(ConvergenceError, match=r"as converged as the periodic solves' own accuracy allows.*larger `tol`"):
        trim(0.3, 1.4, tol=1e-300)


def test_the_periodic_solvers_advice_is_replaced_by_the_trims():
    from rotortfe.models.trim import _as_trim_advice
    from rotortfe.nonlinear import NEARBY_START_HINT

    failed = ConvergenceError(f"Newton did not converge: residual 1e-3.  {NEARBY_START_HINT}")
    assert _as_trim_advice(failed) == "Newton did not converge: residual 1e-3."


def test_a_trim_failing_where_a_floquet_multiplier_crosses_one_says_so():
    # nu_zeta = 0.3, moment trim: a real multiplier crosses 1 between mu = 0.59 and 0.593; the trim at
    # 0.591 failed with advice about starts and folds only, though trims exist just beyond (0.593)
    tr = None
    for mu in (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.55, 0.58, 0.59):
        tr = trim(mu, 0.3, "moment", nt=16, ns=8, start=tr)
    with pytest.raises(ConvergenceError, match=r"rcond\(I - Phi\) = 0\.02.*multiplier of the blade is near 1"):
        trim(0.591, 0.3, "moment", nt=16, ns=8, start=tr)
    beyond = trim(0.593, 0.3, "moment", nt=16, ns=8, start=tr)  # the same branch, past the crossing
    assert abs(beyond.theta1c - tr.theta1c) < 0.03


def test_harmonics_and_rotor_loads_refuse_what_they_cannot_use():
    from rotortfe.models.trim import harmonics, rotor_loads

    q = lambda p: np.column_stack([0.05 + 0.02 * np.cos(p) - 0.03 * np.sin(p)])  # noqa: E731
    q0, q1c, q1s = harmonics(q, n=3)
    np.testing.assert_allclose([q0[0], q1c[0], q1s[0]], [0.05, 0.02, -0.03], atol=1e-15)
    for bad in (0, 2, 2.5):  # (n = 0: NaN; n = 2: q1c doubled; 2.5 taken)
        with pytest.raises((InputError, InputTypeError), match="`n`"):
            harmonics(q, n=bad)
    with pytest.raises(InputError, match="`period`"):
        harmonics(q, period=-1.0)
    with pytest.raises(InputError, match=r"`q_func\(psi\)` must have shape \(16, n\)"):
        harmonics(lambda p: 0.05 + 0.02 * np.cos(p), n=16)  # (a 1-D output broadcast into garbage)
    import rotortfe as rt

    tr = rt.models.trim(0.2, 1.4, "moment")
    loads = rotor_loads(tr.system.g.__self__, tr.solution.q, tr.solution.qdot)
    assert rotor_loads(tr.system, tr.solution.q, tr.solution.qdot) == loads  # (the system: AttributeError)
    with pytest.raises(InputTypeError, match="`model` must be a FlapLag"):
        rotor_loads(rt.models.flapping(), tr.solution.q, tr.solution.qdot)


def test_a_trim_on_a_mesh_that_does_not_resolve_the_blade_says_so():
    import warnings

    from rotortfe.errors import AccuracyWarning
    from rotortfe.nonlinear import resolution_estimate

    coarse = {}
    for method in ("propulsive", "moment"):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            coarse[method] = trim(0.3, method=method, nt=1, ns=3)
        messages = [str(w.message) for w in caught if issubclass(w.category, AccuracyWarning)]
        # one warning: the propulsive trim's start, a moment trim on the same mesh, is not reported apart
        assert len(messages) == 1, messages
        assert f"the blade's periodic solution of the {method} trim at mu = 0.3" in messages[0]
        assert "controls, harmonics and rotor loads" in messages[0]
    assert abs(coarse["moment"].theta0 - 0.1916) > 0.005  # (the moment trim: 0.2014 on (1, 3), 0.1916 on (8, 8))
    # the docstrings' case: theta0 = 0.330 for 0.191, the solution's estimate 6e1
    assert coarse["propulsive"].theta0 == pytest.approx(0.330, abs=1e-3)
    assert resolution_estimate(coarse["propulsive"].system, coarse["propulsive"].solution) > 10
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccuracyWarning)
        fine = trim(0.3, method="moment")  # the default (8, 8): no word
        propulsive = trim(0.3)
    assert fine.theta0 == pytest.approx(0.19161, abs=1e-4) and propulsive.theta0 == pytest.approx(0.191, abs=1e-3)
    # "the defaults (8, 8) resolve the paper's blades to about 1e-8" (1.4e-8 here)
    assert resolution_estimate(fine.system, fine.solution) < 1e-7
