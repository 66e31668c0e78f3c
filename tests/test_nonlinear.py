"""Nonlinear time finite elements: Newton and Levenberg-Marquardt, both modes, linearize."""

import importlib

import numpy as np
import pytest

import rotortfe as rt
from rotortfe.errors import ConvergenceError, InputError, InputTypeError
from rotortfe.reference_nonlinear import periodic_shooting


def duffing(c=0.2, k=1.0, eps=0.5, force=0.3):
    """q'' + c q' + k q + eps q^3 = force cos(psi) (complex-step safe)."""
    return rt.NonlinearSystem([[1.0]], lambda q, v, p: c * v + k * q + eps * q**3 - force * np.cos(p)[:, None])


def pendulums():
    """Two coupled damped pendulums with periodic forcing (2 DOF, sin nonlinearity)."""

    def g(q, v, p):
        out = 0.1 * v + np.sin(q)
        out[:, 0] += 0.3 * (q[:, 0] - q[:, 1]) - 0.2 * np.cos(p)
        out[:, 1] += 0.3 * (q[:, 1] - q[:, 0]) - 0.1 * np.sin(2 * p)
        return out

    return rt.NonlinearSystem(np.diag([1.0, 2.0]), g)


@pytest.fixture(scope="module")
def duffing_ref():
    return periodic_shooting(duffing())


@pytest.mark.parametrize("solver", ["newton", "lm"])
def test_periodic_duffing_against_shooting(duffing_ref, solver):
    r = rt.periodic(duffing(), 8, 12, solver=solver)
    psi = np.linspace(0, 2 * np.pi, 97)
    qmax = np.abs(duffing_ref.q(psi)).max()
    assert np.abs(r.q(psi) - duffing_ref.q(psi)).max() / qmax < 1e-9
    np.testing.assert_allclose(r.qdot0, duffing_ref.x0[1:], atol=1e-9 * qmax)
    assert r.solver == solver and r.residual_history[-1] < 1e-12


def test_lm_and_newton_agree_and_newton_is_quadratic():
    s = pendulums()
    a = rt.periodic(s, 8, 10, solver="newton")
    b = rt.periodic(s, 8, 10, solver="lm")
    np.testing.assert_allclose(a.q_nodes, b.q_nodes, atol=1e-10)
    np.testing.assert_allclose(a.qdot_ends, b.qdot_ends, atol=1e-10)
    h = a.residual_history
    assert h[-1] < 1e-13
    # quadratic: once in the basin, each residual is about the square of the last (log ratio ~ 2)
    k = [i for i in range(1, len(h)) if 1e-13 < h[i] < 1e-2 and h[i - 1] < 1e-1]
    assert k, h
    orders = [np.log(h[i]) / np.log(h[i - 1]) for i in k]
    assert max(orders) > 1.8, (h, orders)


def test_linear_problem_through_the_nonlinear_path_is_the_linear_solution():
    fl = rt.models.flapping()

    def g(q, v, p):
        return (fl.damping(p) @ v[:, :, None])[:, :, 0] + (fl.stiffness(p) @ q[:, :, None])[:, :, 0] - fl.forcing(p)

    a = rt.periodic(rt.NonlinearSystem([[1.0]], g), 4, 8)
    b = rt.periodic(fl, 4, 8)
    np.testing.assert_allclose(a.q_nodes, b.q_nodes, rtol=1e-12, atol=1e-15)
    assert a.iterations == 0  # the paper's initial guess, the linearized problem, is the answer


@pytest.mark.parametrize("solver", ["newton", "lm"])
def test_march_nonlinear_stays_on_the_periodic_orbit(solver):
    s = pendulums()
    p = rt.periodic(s, 8, 10)
    m = rt.march(s, p.q0, p.qdot0, 8, 10, solver=solver)
    np.testing.assert_allclose(m.q_end, p.q0, atol=1e-11)
    np.testing.assert_allclose(m.qdot_end, p.qdot0, atol=1e-11)
    assert len(m.residual_history) == 8 and m.iterations.shape == (8,)


def test_linearize_gives_the_floquet_matrix_of_the_newton_jacobian():
    s = pendulums()
    p = rt.periodic(s, 8, 12)
    f = rt.floquet(rt.linearize(s, p), 8, 12)
    np.testing.assert_allclose(f.transition_matrix, p.transition_matrix, atol=1e-10)
    ref = periodic_shooting(s)
    np.testing.assert_allclose(np.sort(f.exponents.real), np.sort(ref.exponents.real), atol=1e-8)


def test_non_convergence_raises_with_residual():
    with pytest.raises(ConvergenceError, match="residual max-norm") as info:
        rt.periodic(duffing(eps=5.0, force=3.0, c=0.01), 4, 6, max_iterations=1)
    assert info.value.residual > 0


def test_bad_input():
    with pytest.raises(InputError, match="`solver` must be one of"):
        rt.periodic(duffing(), 4, 6, solver="gauss")
    with pytest.raises(InputTypeError, match="NonlinearSystem"):
        rt.linearize(rt.models.flapping(), None)
    with pytest.raises(InputTypeError, match="q\\(psi\\)"):
        rt.linearize(duffing(), object())


def test_initial_guess_x0_is_a_solution_on_any_mesh_and_is_checked():
    s = duffing()
    ref = rt.periodic(s, 8, 12)
    for x0 in (rt.periodic(s, 4, 6), periodic_shooting(s)):  # a coarser result, a reference solution
        r = rt.periodic(s, 8, 12, x0=x0)
        np.testing.assert_allclose(r.q_nodes, ref.q_nodes, atol=1e-12)
        assert r.iterations < ref.iterations
    for bad in (np.zeros(3), np.zeros((8, 12, 1)), "guess"):
        with pytest.raises(InputTypeError, match=r"`x0` must be None or a periodic solution with callables q\(psi\)"):
            rt.periodic(s, 8, 10, x0=bad)
    with pytest.raises(InputError, match=r"`x0`.q\(psi\) must return shape \(72, 1\) .* got \(72, 2\)"):
        rt.periodic(s, 8, 10, x0=rt.periodic(pendulums(), 4, 6))


def test_nearby_periodic_is_the_first_order_update():
    """Error O(d^2) against full Newton solves; (x_j - x) / d is the sensitivity free of the Newton tolerance."""
    from rotortfe.models import flap_lag
    from rotortfe.nonlinear import nearby_periodic, periodic_nonlinear

    base = flap_lag(0.3, 0.03, 0.2, 0.01, -0.05)
    sol = rt.periodic(base, 8, 8)
    steps = [1e-6, 1e-4, 1e-2]
    near = nearby_periodic(base, sol, [flap_lag(0.3, 0.03, 0.2 + d, 0.01, -0.05) for d in steps])
    errors = []
    for d, n in zip(steps, near):
        full = periodic_nonlinear(flap_lag(0.3, 0.03, 0.2 + d, 0.01, -0.05), 8, 8, x0=sol, tol=1e-15)
        errors.append(max(np.abs(n.q_nodes - full.q_nodes).max(), np.abs(n.qdot_ends - full.qdot_ends).max()))
        assert n.nt == 8 and n.ns == 8 and np.all(np.abs(n.q_nodes - sol.q_nodes) > 0)
    orders = np.diff(np.log10(errors)) / np.diff(np.log10(steps))
    assert np.all(orders > 1.9), f"errors {errors}"
    assert errors[0] < 1e-11
    # the update from the (Newton-tolerance) solution of an unchanged system is that solution
    same, = nearby_periodic(base, sol, [base])
    np.testing.assert_array_equal(same.q_nodes, sol.q_nodes)


def test_nearby_periodic_rejects_what_it_cannot_update():
    from rotortfe.nonlinear import nearby_periodic

    base = duffing()
    sol = rt.periodic(base, 4, 6)
    with pytest.raises(InputTypeError, match="`solution` must be a periodic result"):
        nearby_periodic(base, periodic_shooting(base), [base])
    with pytest.raises(InputTypeError, match=r"`systems\[1\]` must be a rotortfe.NonlinearSystem"):
        nearby_periodic(base, sol, [base, "duffing"])
    other_mass = rt.NonlinearSystem([[2.0]], base.g)
    with pytest.raises(InputError, match=r"`systems\[0\]` must have the M"):
        nearby_periodic(base, sol, [other_mass])
    with pytest.raises(InputError, match="nodes of shape"):
        nearby_periodic(pendulums(), sol, [pendulums()])


def _forced(kind, F):
    """Forced oscillators whose plain Newton, from the linearized guess, diverged or stalled."""
    if kind == "duffing":  # hardening; plain Newton diverged to residuals of 1e9 (F = 2.5, 3, 8) or stalled (F = 2)
        return rt.NonlinearSystem(1.0, lambda q, qd, p: 0.1 * qd + q + 0.5 * q**3 - F * np.cos(1.2 * p)[:, None],
                                  period=2 * np.pi / 1.2)
    return rt.NonlinearSystem(1.0, lambda q, qd, p: 0.3 * qd + np.sin(q) - F * np.cos(0.8 * p)[:, None],
                              period=2 * np.pi / 0.8)


@pytest.mark.parametrize("kind, F", [("duffing", 2.0), ("duffing", 3.0), ("duffing", 8.0)])
def test_newton_line_search_converges_from_the_linearized_guess(kind, F):
    s = _forced(kind, F)
    r = rt.periodic(s, 8, 12)
    assert r.residual_history[-1] < 1e-9
    ref = periodic_shooting(s, guess=np.concatenate([r.q0, r.qdot0]))
    psi = np.linspace(0.0, s.period, 40)
    np.testing.assert_allclose(r.q(psi), ref.q(psi), atol=1e-7 * np.abs(ref.q(psi)).max())
    # the line search only acts far from the solution: the last steps are full Newton steps (quadratic)
    h = r.residual_history
    assert any(h[i] < h[i - 1] ** 1.5 for i in range(1, len(h)) if h[i] > 1e-13), h


def test_newton_without_a_descent_direction_says_so():
    """F = 16: from the linearized guess the iteration reaches a point where no step along the Newton
    direction lowers the residual (given as ``x0``, so that no other start is tried)."""
    system = _forced("duffing", 16.0)
    linear = rt.periodic(rt.LinearSystem(1.0, 0.1, 1.0, lambda p: 16.0 * np.cos(1.2 * p)[:, None], period=system.period), 8, 12)
    with pytest.raises(ConvergenceError, match="no step along the Newton direction") as info:
        rt.periodic(system, 8, 12, x0=linear)
    assert info.value.residual > 1.0 and "`x0`" in str(info.value)
    # without x0 no march settles either, and the continuation from the linear problem reaches the orbit
    # (an unstable one: the march could not have found it); it raised before
    sol = rt.periodic(system, 8, 12)
    ref = periodic_shooting(system, guess=np.concatenate([sol.q0, sol.qdot0]))
    np.testing.assert_allclose(np.concatenate([sol.q0, sol.qdot0]), ref.x0, atol=1e-6)
    assert sol.start == "continuation" and np.abs(np.linalg.eigvals(ref.transition_matrix)).max() > 1.0


@pytest.mark.parametrize("cubic, q0, qdot0", [(0.2, 0.744911, 1.002009), (0.0, -0.010648, 1.395841)])
def test_a_far_off_start_does_not_loosen_the_convergence_test(cubic, q0, qdot0):
    """The linearized guess of 0.3 q'|q'| + q + ... is undamped at resonance: residual 7.7e16, and
    tol * that accepted an iterate at residual 5.5e4 (q0 = -46.7, truth 0.74491) without a word."""
    g = lambda q, qd, p: 0.3 * qd * np.abs(qd) + q + cubic * q**3 - 0.5 * np.cos(p)[:, None]  # noqa: E731
    r = rt.periodic(rt.NonlinearSystem(1.0, g), nt=8, ns=14)
    assert r.residual_history[-1] < 1e-11
    np.testing.assert_allclose([r.q0[0], r.qdot0[0]], [q0, qdot0], atol=1e-5)  # shooting; the |q'| kink limits the mesh


def test_a_jacobian_that_is_not_finite_is_named():
    g = lambda q, qd, p: 0.1 * qd + np.sqrt(q) - np.cos(p)[:, None]  # noqa: E731
    with pytest.warns(RuntimeWarning), pytest.raises(InputError, match="Jacobian of `g` is not finite at psi"):
        rt.periodic(rt.NonlinearSystem(1.0, g), 8, 12)  # was NoUniquePeriodicSolution "resonance"


@pytest.mark.parametrize("g", [
    lambda q, qd, p: 0.3 * qd**3 + q - 0.5 * np.cos(p)[:, None],  # damping that vanishes at q' = 0
    lambda q, qd, p: 0.2 * qd + q**3 - np.cos(p)[:, None],  # no linear stiffness (Ueda's oscillator)
])
def test_without_a_linearized_guess_the_march_from_rest_gives_the_start(g):
    # the linearized problem is resonant (or has no stiffness): both raised NoUniquePeriodicSolution
    system = rt.NonlinearSystem(1.0, g)
    sol = rt.periodic(system, 8, 12)
    assert sol.start == "settled march" and sol.residual_history[-1] < 1e-11
    ref = periodic_shooting(system, np.concatenate([sol.q0, sol.qdot0]) + 1e-3)
    np.testing.assert_allclose(np.concatenate([sol.q0, sol.qdot0]), ref.x0, atol=1e-7)


def test_a_resonant_linearized_guess_says_to_give_x0():
    # undamped: the linearized problem is resonant and no march from rest settles
    g = lambda q, qd, p: q + 0.1 * q**3 - 0.5 * np.cos(p)[:, None]  # noqa: E731
    with pytest.raises(rt.errors.NoUniquePeriodicSolution,
                       match="default initial guess.*from rest did not settle.*`x0`") as info:
        rt.periodic(rt.NonlinearSystem(1.0, g), 8, 12)
    assert info.value.rcond < 1e-10


def test_newton_options_through_periodic():
    s = duffing()
    a = rt.periodic(s, 8, 10, newton_tol=1e-6)
    b = rt.periodic(s, 8, 10)
    assert len(a.residual_history) < len(b.residual_history)
    with pytest.raises(InputTypeError, match=r"unexpected keyword argument\(s\) \['bogus'\] for a NonlinearSystem"):
        rt.periodic(s, 8, 10, bogus=1)
    with pytest.raises(InputError, match="`newton_tol`"):
        rt.periodic(s, 8, 10, tol=1e-8)


@pytest.mark.parametrize("name", ["duffing", "pendulum"])
def test_newton_restarts_from_a_settled_march(name):
    """The linearized guess leads to no solution (the jump of a hardening Duffing oscillator; a
    pendulum): Newton stalled ("no step lowers the residual") at every mesh; the stable orbit is
    what a march from there settles onto (helper probe, checked against shooting)."""
    if name == "duffing":
        g, T = (lambda q, qd, p: 0.1 * qd + q + 0.5 * q**3 - 0.3 * np.cos(1.2 * p)[:, None]), 2 * np.pi / 1.2
    else:
        g, T = (lambda q, qd, p: 0.2 * qd + np.sin(q) - 0.5 * np.cos(0.8 * p)[:, None]), 2 * np.pi / 0.8
    s = rt.NonlinearSystem(1.0, g, period=T)
    r = rt.periodic(s, 8, 12)
    ref = periodic_shooting(s, guess=np.concatenate([r.q0, r.qdot0]))
    psi = np.linspace(0.0, T, 40)
    np.testing.assert_allclose(r.q(psi), ref.q(psi), atol=1e-9)
    assert r.residual_history[-1] < 1e-11


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"tol": "a"}, rt.errors.InputTypeError, "`tol` must be a real number"),
    ({"tol": -1.0}, rt.errors.InputError, "`tol` must be > 0"),
    ({"tol": float("nan")}, rt.errors.InputError, "`tol` must be finite"),
    ({"max_iterations": 2.5}, rt.errors.InputTypeError, "`max_iterations` must be an integer"),
    ({"max_iterations": 0}, rt.errors.InputError, "`max_iterations` must be >= 1"),
])
def test_nonlinear_march_checks_its_newton_options(kwargs, exc, match):
    # they were raw TypeErrors, or (tol = -1, nan) a ConvergenceError for a converged step
    with pytest.raises(exc, match=match):
        rt.march(duffing(), [0.1], [0.0], 4, 6, **kwargs)


def test_levenberg_marquardt_restarts_from_the_settled_march_as_newton_does():
    # a forced Duffing oscillator: LM stalled at residual 0.03-0.12 from the linearized guess on
    # (2, 8), (4, 10) and (8, 12), where Newton (which restarts from the settled march) converged
    w = 1.3
    s = rt.NonlinearSystem(1.0, lambda q, qd, psi: 0.2 * qd + q + 0.5 * q**3 - np.cos(w * psi)[:, None],
                           period=2 * np.pi / w)
    for nt, ns in ((2, 8), (4, 10)):
        newton = rt.periodic(s, nt, ns, solver="newton")
        lm = rt.periodic(s, nt, ns, solver="lm")
        assert lm.method == "lm"
        np.testing.assert_allclose(lm.q_nodes, newton.q_nodes, rtol=0, atol=1e-9)


@pytest.mark.parametrize("scale", [1e-3, 1e-9])
def test_newton_does_not_depend_on_the_overall_scale_of_the_equations(scale):
    # M and g both times 1e-9 (the same physics): Newton took the linearized guess (4 % off) for
    # converged, with 0 iterations; march from q0 = 0.5 never moved at 1e-12
    w = 1.4
    g = lambda q, v, p: 0.1 * v + q + 0.5 * q**3 - 0.3 * np.cos(w * p)[:, None]  # noqa: E731
    base = rt.NonlinearSystem(1.0, g, period=2 * np.pi / w)
    scaled = rt.NonlinearSystem(scale, lambda q, v, p: scale * g(q, v, p), period=2 * np.pi / w)
    ref = rt.periodic(base, 16, 10)
    for solver in ("newton", "lm"):
        r = rt.periodic(scaled, 16, 10, solver=solver)
        np.testing.assert_allclose(r.q_nodes, ref.q_nodes, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rt.march(scaled, [0.5], [0.0], 16, 10).q_end,
                               rt.march(base, [0.5], [0.0], 16, 10).q_end, rtol=0, atol=1e-12)


def _in_units(u, cube):
    """x'' + 0.2 x' + x + 0.5 cube(x) = 0.3 cos psi written for q = u x (the same physics)."""
    return lambda q, v, psi: u * (0.2 * v / u + q / u + 0.5 * cube(q / u) - 0.3 * np.cos(psi)[:, None])


@pytest.mark.parametrize("u", [1e-3, 1e-6, 1e-9])
def test_newton_converges_relative_to_the_states_own_scale(u):
    # the residual and step tests have absolute floors: one DOF in units 1e-6 stopped at residual
    # 7e-13 <= 1e-12 with q 1.2e-5 off (relative); 1e-9: periodic 3.7e-3 off, march 4.7e-4
    cube = lambda x: x**3  # noqa: E731
    base = rt.NonlinearSystem(1.0, _in_units(1.0, cube))
    scaled = rt.NonlinearSystem(1.0, _in_units(u, cube))
    ref = rt.periodic(base, 16, 8)
    for solver in ("newton", "lm"):
        r = rt.periodic(scaled, 16, 8, solver=solver)
        np.testing.assert_allclose(r.q_nodes / u, ref.q_nodes, rtol=0, atol=1e-12)
    marched = rt.march(scaled, [0.5 * u], [0.0], 16, 8).q / u
    np.testing.assert_allclose(marched, rt.march(base, [0.5], [0.0], 16, 8).q, rtol=0, atol=1e-12)


@pytest.mark.parametrize("D, S", [(1e12, 1.0), (1e6, 1e-13), (1e6, 1e-9), (1e-3, 1e6), (1e-6, 1e9)])
def test_rescaled_states_and_equations_give_the_same_orbit(D, S):
    # q = D p with the equations times S (the same physics).  Found by a probe: D = 1e12 (|p| ~ 2e-12)
    # stopped at steps of 5 % of the state (9e-3 off); D = 1e6, S = 1e-13 returned an orbit 130 % off
    # (Newton and LM: the residual test was absolute against terms of 1e-13); D = 1e-3, S = 1e6 made
    # march raise "the Jacobian is singular or wrong" at residual 1.7e-8, roundoff of terms of 1e6
    w = 1.2
    g = lambda q, qd, p: 0.1 * qd + q + 0.5 * q**3 - 2.0 * np.cos(w * p)[:, None]  # noqa: E731
    base = rt.NonlinearSystem(1.0, g, period=2 * np.pi / w)
    scaled = rt.NonlinearSystem(S * D, lambda p, pd, ps: S * g(D * p, D * pd, ps), period=2 * np.pi / w)
    ref = rt.periodic(base, 16, 8)
    for solver in ("newton", "lm"):
        r = rt.periodic(scaled, 16, 8, solver=solver)
        np.testing.assert_allclose(D * r.q_nodes, ref.q_nodes, rtol=0, atol=1e-10)
    marched = rt.march(scaled, [0.5 / D], [-0.3 / D], 16, 8, revolutions=3)
    np.testing.assert_allclose(D * marched.q_end, rt.march(base, [0.5], [-0.3], 16, 8, revolutions=3).q_end,
                               rtol=0, atol=1e-9)


@pytest.mark.parametrize("u", [1e-3, 1e-6, 1e3])
def test_finite_difference_jacobians_step_relative_to_the_states_scale(u):
    # a non-analytic g (np.abs) gets central differences; their step had an absolute floor of
    # 1e-6: in units 1e-6 the Floquet multipliers came out 0.24 off, in units 1e-3 5.7e-11
    quadratic = lambda x: x * np.abs(x)  # noqa: E731
    scaled = rt.NonlinearSystem(1.0, _in_units(u, quadratic))
    assert scaled.jacobian_method == "finite-difference"
    exact = rt.NonlinearSystem(1.0, _in_units(1.0, quadratic), jacobian=lambda q, v, psi: (
        (1.0 + np.abs(q[:, 0]))[:, None, None], np.full((len(psi), 1, 1), 0.2)))
    ref = rt.periodic(exact, 16, 8)
    r = rt.periodic(scaled, 16, 8)
    np.testing.assert_allclose(r.q_nodes / u, ref.q_nodes, rtol=0, atol=1e-12)
    mult = rt.floquet(rt.linearize(scaled, r), 16, 8).multipliers
    mult_ref = rt.floquet(rt.linearize(exact, ref), 16, 8).multipliers
    np.testing.assert_allclose(np.sort_complex(mult), np.sort_complex(mult_ref), rtol=0, atol=1e-10)


def test_a_complex_g_is_refused_by_name():
    # periodic() died in a raw numpy casting error; march() returned a complex q_end
    s = rt.NonlinearSystem(1.0, lambda q, v, p: q + 0.1 * v - np.exp(1j * p)[:, None])
    for call in (lambda: rt.periodic(s, 8, 6), lambda: rt.march(s, [0.0], [0.0], 8, 6)):
        with pytest.raises(rt.errors.InputTypeError, match="`g` returned complex values"):
            call()
    real = rt.NonlinearSystem(1.0, lambda q, v, p: q + 0.1 * v - np.exp(1j * p).real[:, None])
    assert rt.periodic(real, 8, 6).q_nodes.dtype == float


def test_march_of_a_nonlinear_system_names_unknown_options():
    s = rt.NonlinearSystem(1.0, lambda q, v, p: q + 0.1 * v - np.cos(p)[:, None])
    with pytest.raises(rt.errors.InputTypeError, match=r"unexpected keyword argument\(s\) \['x0'\] for marching"):
        rt.march(s, [0.0], [0.0], 8, 6, x0=None)


def _duffing_g(q, v, p):
    return 0.2 * v + q + 0.5 * q**3 - 0.3 * np.cos(p)[:, None]


def test_an_analytic_jacobian_that_disagrees_with_g_is_refused_by_entry():
    # a slip in dg/dq (3 q^2 written 1.5 q^2) made Newton slower and linearize/floquet silently wrong
    wrong = lambda q, v, p: ((1.0 + 0.75 * q**2)[:, :, None], np.full((len(p), 1, 1), 0.2))  # noqa: E731
    with pytest.raises(InputError, match=r"dg\[0\]/dq\[0\] = .* against .*check_jacobian=False"):
        rt.NonlinearSystem(1.0, _duffing_g, jacobian=wrong)
    right = lambda q, v, p: ((1.0 + 1.5 * q**2)[:, :, None], np.full((len(p), 1, 1), 0.2))  # noqa: E731
    assert rt.NonlinearSystem(1.0, _duffing_g, jacobian=right).jacobian_method == "analytic"
    assert rt.NonlinearSystem(1.0, _duffing_g, jacobian=wrong, check_jacobian=False).jacobian_method == "analytic"
    with pytest.raises(InputTypeError, match="`check_jacobian` must be True or False"):
        rt.NonlinearSystem(1.0, _duffing_g, jacobian=right, check_jacobian="no")


def test_a_jacobian_with_swapped_indices_is_refused():
    # dg_dq[:, i, k] = dg_i / dq_k: a transposed coupling term is wrong for a non-symmetric one
    def g(q, v, p):
        return np.stack([q[:, 0] + 0.5 * q[:, 1] ** 2 + 0.1 * v[:, 0], q[:, 1] + 0.1 * v[:, 1] - np.cos(p)], axis=1)

    def transposed(q, v, p):
        jq = np.zeros((len(p), 2, 2))
        jq[:, 0, 0] = jq[:, 1, 1] = 1.0
        jq[:, 1, 0] = q[:, 1]  # belongs at [0, 1]
        return jq, np.broadcast_to(0.1 * np.eye(2), (len(p), 2, 2)).copy()

    with pytest.raises(InputError, match=r"dg\[[01]\]/dq\[[01]\]"):
        rt.NonlinearSystem(np.eye(2), g, jacobian=transposed)


def test_the_result_names_the_route_that_solved_the_last_newton_step():
    # q'' - 10 q' + q + 0.1 q^3 = cos psi: on 2 elements the linearization grows e^31 per element, which
    # the structured route gives to the sparse one (ELEMENT_GROWTH); the result said 'structured'
    g = lambda q, v, psi: -10.0 * v + q + 0.1 * q**3 - np.cos(psi)[:, None]  # noqa: E731
    system = rt.NonlinearSystem(1.0, g)
    coarse, fine = rt.periodic(system, 2, 16), rt.periodic(system, 64, 16)
    assert coarse.method == "sparse" and fine.method == "structured"
    np.testing.assert_allclose(coarse.q0, fine.q0, rtol=1e-7)


def _negative_damping_duffing(c, force, k=1.0, a=1.0):
    return rt.NonlinearSystem(1.0, lambda q, v, psi: c * v + k * q + a * q**3 - force * np.cos(psi)[:, None])


@pytest.mark.parametrize("c, force", [(-0.2, 2.0), (-0.05, 1.0)])
def test_newton_reaches_an_unstable_orbit_by_continuation_from_the_linear_problem(c, force):
    # the linearized guess (amplitude force / |c| at resonance) stalls Newton and no march settles onto an
    # unstable orbit: both raised "the Jacobian is singular or wrong"; continuation in the nonlinear part
    system = _negative_damping_duffing(c, force)
    sol = rt.periodic(system, 8, 12)
    ref = periodic_shooting(system, np.concatenate([sol.q0, sol.qdot0]))
    np.testing.assert_allclose(np.concatenate([sol.q0, sol.qdot0]), ref.x0, atol=1e-6)
    fine = rt.periodic(system, 16, 14, x0=sol)
    np.testing.assert_allclose(np.concatenate([fine.q0, fine.qdot0]), ref.x0, atol=1e-9)
    # the orbit is unstable (so the march could not find it) and it is the mirror image of the damped
    # system's stable orbit (psi -> -psi maps c to -c): q0 equal, q'0 of opposite sign
    assert np.abs(rt.floquet(rt.linearize(system, fine), 16, 14).multipliers).max() > 1.0
    mirror = rt.periodic(_negative_damping_duffing(-c, force), 16, 14)
    np.testing.assert_allclose([mirror.q0[0], -mirror.qdot0[0]], [fine.q0[0], fine.qdot0[0]], atol=1e-10)


@pytest.mark.parametrize("solver", ["newton", "lm"])
def test_a_march_that_does_not_settle_and_a_continuation_that_stalls_are_reported(solver):
    # (LM does not continue: its failing continuation took 67 s on (64, 12); it says that Newton would)
    # a softening spring forced hard with negative damping: no march settles, and the branch from the
    # linear problem folds.  (The hardening Duffing with F = 16 on (2, 8), which stood for a march that
    # does not settle, is now solved by the continuation: an unstable orbit, 5e-3 from shooting's.)
    system = _negative_damping_duffing(-0.1, 5.0, k=4.0, a=-1.0)
    match = r"stalled at lambda = 0\.2\d* .*fold" if solver == "newton" else "solver='newton' tries a continuation"
    with pytest.raises(ConvergenceError, match=match) as info:
        rt.periodic(system, 8, 12, solver=solver)
    assert "did not settle onto a periodic orbit either" in str(info.value) and info.value.residual > 0


def test_a_g_and_jacobian_that_disagrees_with_g_is_refused():
    # it returned 2 g beside a right Jacobian: Newton (which calls it) solved q'' + 2 g = 0, silently
    g = _duffing_g
    jac = lambda q, v, p: (1.0 + 1.5 * q[:, :, None] ** 2, np.full(q.shape + (1,), 0.2))  # noqa: E731
    with pytest.raises(InputError, match="`g_and_jacobian` disagrees with `g`"):
        rt.NonlinearSystem(1.0, g, jacobian=jac, g_and_jacobian=lambda q, v, p: (2.0 * g(q, v, p), *jac(q, v, p)))
    wrong_jac = lambda q, v, p: (2.0 * jac(q, v, p)[0], jac(q, v, p)[1])  # noqa: E731
    with pytest.raises(InputError, match="`g_and_jacobian` disagrees with `jacobian`: its dg_dq"):
        rt.NonlinearSystem(1.0, g, jacobian=jac, g_and_jacobian=lambda q, v, p: (g(q, v, p), *wrong_jac(q, v, p)))
    same = rt.NonlinearSystem(1.0, g, jacobian=jac, g_and_jacobian=lambda q, v, p: (g(q, v, p), *jac(q, v, p)))
    assert same.jacobian_method == "analytic"


def test_linearize_checks_the_solution_against_the_system():
    one = rt.NonlinearSystem(1.0, _duffing_g)
    two = rt.periodic(pendulums(), 8, 10)
    with pytest.raises(InputError, match=r"`solution`.q\(psi\) must return shape \(2, 1\)"):
        rt.linearize(one, two)  # floquet blamed `C`(psi) for the wrong shape
    g2 = lambda q, v, p: 0.2 * v + q + 0.5 * q**3 - 0.3 * np.cos(2.0 * p)[:, None]  # noqa: E731
    other_period = rt.periodic(rt.NonlinearSystem(1.0, g2, period=np.pi), 4, 10)
    with pytest.raises(InputError, match="`solution` has period 3.14159; `system` has 6.28319"):
        rt.linearize(one, other_period)

    class Float32Period:  # (a numpy scalar period was not compared)
        q, qdot, period = other_period.q, other_period.qdot, np.float32(np.pi)

    with pytest.raises(InputError, match="`solution` has period 3.14159"):
        rt.linearize(one, Float32Period())


def test_a_single_precision_g_is_refused():
    g32 = lambda q, v, p: _duffing_g(q, v, p).astype(np.float32)  # noqa: E731
    with pytest.raises(InputTypeError, match="`g` returned float32 values"):
        rt.periodic(rt.NonlinearSystem(1.0, g32), 8, 12)  # Newton stalled at 5e-10, "the Jacobian is wrong"


def test_reference_nonlinear_is_an_attribute_of_a_fresh_import():
    import subprocess
    import sys

    code = "import rotortfe as rt; print(rt.reference_nonlinear.periodic_shooting.__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "periodic_shooting", out.stderr


def test_a_trial_state_with_a_singular_linearization_is_a_halved_step_not_the_end():
    # (a forced van der Pol oscillator on (16, 10) raised NoUniquePeriodicSolution, rcond 8e-15, from
    # a trial state of the line search: the fallbacks (settled march, continuation) never ran)
    vdp = rt.NonlinearSystem(np.eye(1), lambda q, v, p: -0.2 * (1 - q**2) * v + q - np.cos(p)[:, None])
    fine = rt.periodic(vdp, 8, 12)
    for mesh in ((16, 10), (16, 12)):
        sol = rt.periodic(vdp, *mesh)
        assert abs(sol.q0[0] - fine.q0[0]) < 1e-8, (mesh, sol.q0, sol.start)


def test_g_undefined_at_a_trial_or_probe_state_does_not_end_the_solve():
    from rotortfe.errors import OutsideModelDomain

    # a barrier spring, singular at |q| = 1: the residual scale's probe R(x + 1) raised at q = 1,
    # though the orbit stays below |q| = 0.11
    with np.errstate(divide="ignore", invalid="ignore"):
        barrier = rt.NonlinearSystem(np.eye(1), lambda q, v, p: 0.3 * v + 2 * q / (1 - q**2) - 0.1 * np.cos(p)[:, None])
        sol = rt.periodic(barrier, 16, 10)
        assert abs(sol.q0[0] - rt.periodic(barrier, 32, 10).q0[0]) < 1e-9 and np.abs(sol.q_nodes).max() < 0.2

    # undefined beyond |q| = 1.5, where the linearized guess (|q| ~ 5, near resonance) lies: the march
    # from rest settles inside the domain
    def g(q, v, p):
        return np.where(np.abs(q) < 1.5, 0.1 * v + q + q**3 - 0.5 * np.cos(p)[:, None], np.nan)

    domain = rt.NonlinearSystem(np.eye(1), g)
    sol = rt.periodic(domain, 16, 10)
    assert sol.start == "settled march" and np.abs(sol.q_nodes).max() < 1.5
    settled = rt.march(domain, [0.0], [0.0], 16, 10, revolutions=40)
    assert abs(settled.q_end[0] - sol.q0[0]) < 1e-6
    with pytest.raises(OutsideModelDomain, match=r"at psi = 0\.0, q = \[2\.0\], q' = \[0\.0\]"):
        domain.residual(np.array([[2.0]]), np.array([[0.0]]), np.array([0.0]))  # (the message named no state)


def test_x0_of_another_period_or_a_march_is_refused_with_the_reason():
    # (x0 of the oscillator forced at 1/rev for one forced at 1.2/rev ran Newton to its iteration limit)
    w = 1.2
    fast = rt.NonlinearSystem(np.eye(1), lambda q, v, p: 0.1 * v + q + 0.5 * q**3 - 0.4 * np.cos(w * p)[:, None],
                              period=2 * np.pi / w)
    slow = rt.NonlinearSystem(np.eye(1), lambda q, v, p: 0.1 * v + q + 0.5 * q**3 - 0.4 * np.cos(p)[:, None])
    with pytest.raises(InputError, match=r"`x0` has period 6\.28319; `system` has 5\.23599"):
        rt.periodic(fast, 8, 10, x0=rt.periodic(slow, 8, 10))
    with pytest.raises(InputTypeError, match="a march has no periodic q.*q_at covers the marched interval only"):
        rt.periodic(slow, 8, 10, x0=rt.march(slow, [0.0], [0.0], 8, 10))
    rt.periodic(fast, 8, 10, x0=rt.periodic(fast, 4, 10))  # the same period: taken


@pytest.mark.filterwarnings("ignore::rotortfe.errors.AccuracyWarning")
def test_newton_halves_a_step_into_singular_element_equations():
    # q'' + 0.2 q' + e^q - 1 = 0.5 cos psi: a full Newton step from the linearized guess reached q = 414,
    # where e^q ~ 1e180 made the element equations singular, and SingularMatrixError ended the solve on
    # (2, 8), (2, 16), (8, 20) and in periodic(tol=) at every tol; the orbit itself is benign (|q| < 1.2)
    system = rt.NonlinearSystem(1.0, lambda q, qd, p: 0.2 * qd + np.expm1(q) - 0.5 * np.cos(p)[:, None])
    fine = rt.periodic(system, 16, 20)
    with np.errstate(over="ignore"):
        for nt, ns in [(2, 8), (2, 16), (8, 20)]:
            r = rt.periodic(system, nt, ns)
            off = np.abs(fine.q(r.psi_nodes) - r.q_nodes).max() / np.abs(fine.q_nodes).max()
            assert off <= 3e-3, (nt, ns, off)  # measured 1.1e-3 on (2, 8) (at its nodes, relative)
        r = rt.periodic(system, tol=1e-6)
    assert np.abs(fine.q(r.psi_nodes) - r.q_nodes).max() <= 1e-6 * np.abs(fine.q_nodes).max()


_DUFFING = (lambda q, v, p: 0.1 * v + q + 0.5 * q**3 - 0.4 * np.cos(p)[:, None])
# lightly damped, near its 1/3 superharmonic resonance: the coarse meshes' errors are amplified
_NEAR_SUPERHARMONIC = (lambda q, v, p: 0.05 * v + 9 * q + 2 * q**3 - np.cos(p)[:, None])


def _accuracy_warnings(f):
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = f()
    return out, [str(w.message) for w in caught if issubclass(w.category, rt.errors.AccuracyWarning)]


def test_a_mesh_that_does_not_resolve_the_nonlinear_solution_is_reported():
    s = rt.NonlinearSystem(np.eye(1), _DUFFING)
    ref = rt.periodic(s, 32, 14)
    grid = np.linspace(0.0, 2 * np.pi, 200)
    r, caught = _accuracy_warnings(lambda: rt.periodic(s, 1, 5))
    error = np.abs(r.q(grid) - ref.q(grid)).max() / np.abs(ref.q(grid)).max()
    assert error > 0.3  # (36 % off)
    assert len(caught) == 1 and "(NT, NS) = (1, 5) does not resolve the periodic solution" in caught[0]
    assert f"{rt.nonlinear.resolution_estimate(s, r):.1e}" in caught[0]
    # a resolved mesh: no word, and an estimate that bounds its error (twice the bubble correction)
    r, caught = _accuracy_warnings(lambda: rt.periodic(s, 8, 8))
    assert caught == []
    error = np.abs(r.q_nodes - ref.q(r.psi_nodes)).max() / np.abs(ref.q_nodes).max()  # 1.6e-8
    assert 1.0 < rt.nonlinear.resolution_estimate(s, r) / error < 4.0
    # the bare solver (trim's loop, error control's trials) does not check
    _, caught = _accuracy_warnings(lambda: rt.nonlinear.periodic_nonlinear(s, 1, 5))
    assert caught == []


@pytest.mark.parametrize("mesh", [(2, 5), (4, 4), (8, 3)])  # 5.2, 5.9, 5.0 % off; local 1.7e-3, 3.5e-3, 1.0e-3
def test_a_near_resonant_amplification_the_local_estimate_misses_is_reported(mesh):
    s = rt.NonlinearSystem(np.eye(1), _NEAR_SUPERHARMONIC)
    ref = rt.periodic(s, 32, 14)
    r, caught = _accuracy_warnings(lambda: rt.periodic(s, *mesh, x0=ref))
    error = np.abs(r.q_nodes - ref.q(r.psi_nodes)).max() / np.abs(ref.q_nodes).max()
    local = rt.nonlinear.resolution_estimate(s, r)
    assert error > 0.05 and local < rt.nonlinear.RESOLUTION_WARN
    # (rcond does not show the resonance on this mesh: the band of the local estimate asks)
    assert r.rcond > importlib.import_module("rotortfe.periodic").RESONANCE_CHECK
    assert len(caught) == 1 and "the estimated error of a Floquet multiplier of its perturbations is" in caught[0]
    _, caught = _accuracy_warnings(lambda: rt.periodic(s, 8, 8, x0=ref))  # 2.8e-8 off
    assert caught == []


def test_a_solution_whose_error_cannot_be_estimated_is_reported(monkeypatch):
    s = rt.NonlinearSystem(np.eye(1), _DUFFING)
    r = rt.nonlinear.periodic_nonlinear(s, 4, 6)

    def fails(system, solution):
        raise rt.errors.OutsideModelDomain("g is not defined at q = 2")

    monkeypatch.setattr(rt.nonlinear, "_local_estimate", fails)
    _, caught = _accuracy_warnings(lambda: rt.nonlinear.check_resolution(s, r))
    assert len(caught) == 1 and "cannot be estimated: g is not defined at q = 2" in caught[0]


def test_a_march_on_a_mesh_that_does_not_resolve_it_is_reported():
    from scipy.integrate import solve_ivp

    s = rt.NonlinearSystem(np.eye(1), _DUFFING)
    span = 20 * np.pi
    ref = solve_ivp(lambda t, y: [y[1], 0.4 * np.cos(t) - 0.1 * y[1] - y[0] - 0.5 * y[0] ** 3], (0.0, span),
                    [0.5, 0.0], method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    psi = np.linspace(0.0, span, 400)
    for mesh, off in (((1, 3), 100.0), ((2, 4), 0.05)):  # 122 and 0.074 times max|q| off after 10 revolutions
        r, caught = _accuracy_warnings(lambda: rt.march(s, [0.5], [0.0], *mesh, revolutions=10))
        error = np.abs(r.q_at(psi)[:, 0] - ref.sol(psi)[0]).max() / np.abs(ref.sol(psi)[0]).max()
        assert error > off
        assert len(caught) == 1 and f"(NT, NS) = {mesh} does not resolve the marched solution" in caught[0]
        assert "errors add up along a march" in caught[0]
    r, caught = _accuracy_warnings(lambda: rt.march(s, [0.5], [0.0], 8, 8, revolutions=10))
    error = np.abs(r.q_at(psi)[:, 0] - ref.sol(psi)[0]).max() / np.abs(ref.sol(psi)[0]).max()  # 7.7e-8
    assert caught == [] and 0.5 < rt.nonlinear.resolution_estimate(s, r) / error < 2.0
    _, caught = _accuracy_warnings(lambda: rt.nonlinear.march_nonlinear(s, [0.5], [0.0], 1, 3, revolutions=10))
    assert caught == []  # (the bare march: the settling march of periodic()'s second start calls it)


def test_the_resolution_estimate_checks_what_it_is_given():
    s = rt.NonlinearSystem(np.eye(1), _DUFFING)
    r = rt.nonlinear.periodic_nonlinear(s, 4, 6)
    with pytest.raises(InputTypeError, match="`system` must be a rotortfe.NonlinearSystem"):
        rt.nonlinear.resolution_estimate(rt.models.flapping(), r)
    with pytest.raises(InputTypeError, match="`solution` must be a NonlinearPeriodicResult"):
        rt.nonlinear.check_resolution(s, r.q_nodes)
    two = rt.NonlinearSystem(np.eye(2), lambda q, v, p: 0.1 * v + q + 0.5 * q**3)
    with pytest.raises(InputError, match="`solution` has 1 DOFs, `system` 2"):
        rt.nonlinear.resolution_estimate(two, r)
