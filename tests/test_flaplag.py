"""Flap-lag blade (Eq. 8): aerodynamics, span quadrature, Jacobians, hover and forward-flight checks."""

import importlib.util

import numpy as np
import pytest

import rotortfe
from rotortfe import reference_nonlinear as rn
from rotortfe.errors import InputError
from rotortfe.models import aero, flap_lag
from rotortfe.studies.flaplag import linearized

HAS_TFE = importlib.util.find_spec("rotortfe.nonlinear") is not None
needs_tfe = pytest.mark.skipif(not HAS_TFE, reason="rotortfe.nonlinear (finite-element solver) not available")

PSI = np.linspace(0, 2 * np.pi, 37)[:-1]
# a forward-flight condition with reverse flow (mu = 0.4) and a lead-lagged, flapped blade
Q = np.stack([0.06 + 0.02 * np.cos(PSI), -0.01 + 0.005 * np.sin(PSI)], axis=1)
QD = np.stack([-0.02 * np.sin(PSI), 0.005 * np.cos(PSI)], axis=1)
# controls near the moment trim at mu = 0.3 (inputs, not expected results)
FORWARD = dict(mu=0.3, inflow=0.035, theta0=0.19, theta1c=0.02, theta1s=-0.12)


def test_velocities_match_the_rotation_matrices():
    """U_T, U_P equal -w.y1, -w.z1 for w = air - section velocity, C = Rz(psi) Ry(-beta) Rz(zeta)."""
    rng = np.random.default_rng(1)
    b, z, bd, zd, psi, r = rng.uniform(-0.5, 0.5, 6)
    mu, lam = 0.35, 0.04

    def rz(t):
        return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])

    def ry(t):
        return np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])

    def x1(p, bb, zz):
        return (rz(p) @ ry(-bb) @ rz(zz))[:, 0]

    h = 1e-6  # d/dpsi of r x1 along the motion (psi, beta + bd psi, zeta + zd psi)
    vel = r * (x1(psi + h, b + bd * h, z + zd * h) - x1(psi - h, b - bd * h, z - zd * h)) / (2 * h)
    frame = rz(psi) @ ry(-b) @ rz(z)
    w = np.array([mu, 0.0, -lam]) - vel
    u_t, u_p = aero.section_velocities(b, z, bd, zd, psi, r, mu, lam)
    assert abs(u_t - (-w @ frame[:, 1])) < 1e-9
    assert abs(u_p - (-w @ frame[:, 2])) < 1e-9


def test_drag_lags_the_blade_in_hover():
    """Corrected sign of Eq. (2): with drag only the lag moment is negative (lags the blade back)."""
    blade = flap_lag(0.0, 0.05, 0.15, c1=5.7, d0=0.01).g.__self__
    m = blade.moments(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1))
    nodrag = flap_lag(0.0, 0.0, 0.0, c1=0.0, d0=0.01).g.__self__.moments(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1))
    # pure drag at zero pitch and inflow: M_zeta = -gamma/(2a) d0 int r^3 dr = -gamma d0 / (8 a)
    assert nodrag[0, 1] == pytest.approx(-5.0 * 0.01 / (8 * 5.7), rel=1e-12)
    assert m[0, 0] > 0


def _plain_rule(n):
    t, w = np.polynomial.legendre.leggauss(n)
    return (t + 1) / 2, w / 2


def test_span_integral_converges_exponentially_with_the_reverse_flow_split():
    ref = flap_lag(0.4, 0.05, 0.2, n_span=160).g(Q, QD, PSI)
    errs = []
    counts = [4, 8, 12, 16, 24]
    for n in counts:
        errs.append(np.max(np.abs(flap_lag(0.4, 0.05, 0.2, n_span=n).g(Q, QD, PSI) - ref)))
    rates = np.diff(np.log10(errs)) / np.diff(counts)
    assert errs[-1] < 1e-10, f"errors {errs}"
    assert np.all(rates < -0.15), f"log10 error per added point {rates} (errors {errs})"

    # the same integral with one Gauss rule over [0, 1] (no split) converges slowly
    model = flap_lag(0.4, 0.05, 0.2).g.__self__
    r, w = _plain_rule(48)
    u_t, u_p = aero.section_velocities(Q[:, :1], Q[:, 1:], QD[:, :1], QD[:, 1:], PSI[:, None], r, 0.4, 0.05)
    f_n, f_z, _ = aero.section_loads(u_t, u_p, 0.2, 0.0, 5.7, 0.01, 0.0, 0.0)
    plain = 5.0 / (2 * 5.7) * np.sum(w * r * f_z, axis=1)
    split = model.moments(Q, QD, PSI)[:, 1]
    exact = flap_lag(0.4, 0.05, 0.2, n_span=160).g.__self__.moments(Q, QD, PSI)[:, 1]
    assert np.max(np.abs(plain - exact)) > 1e3 * np.max(np.abs(split - exact))


@pytest.mark.parametrize("jacobian", ["complex-step", "analytic"])
def test_jacobian_includes_the_moving_reverse_flow_jump(jacobian):
    system = flap_lag(0.4, 0.05, 0.2, d1=0.1, d2=0.5, jacobian=jacobian)
    assert system.jacobian_method == jacobian
    jq, jv = system.jacobians(Q, QD, PSI)
    h = 1e-6
    for k in range(2):
        e = np.zeros_like(Q)
        e[:, k] = h
        fd_q = (system.g(Q + e, QD, PSI) - system.g(Q - e, QD, PSI)) / (2 * h)
        fd_v = (system.g(Q, QD + e, PSI) - system.g(Q, QD - e, PSI)) / (2 * h)
        assert np.max(np.abs(jq[:, :, k] - fd_q)) < 1e-7
        assert np.max(np.abs(jv[:, :, k] - fd_v)) < 1e-7


@pytest.mark.parametrize("inertia", ["truncated", "full"])
@pytest.mark.parametrize("mu", [0.0, 0.4])
def test_analytic_jacobian_equals_the_complex_step_one(mu, inertia):
    """Differentiating the split span rule (moving r* included) = complex step through g, to roundoff."""
    rng = np.random.default_rng(7)
    n = 300
    q = rng.uniform(-0.2, 0.2, (n, 2))
    qd = rng.uniform(-0.2, 0.2, (n, 2))
    psi = rng.uniform(0.0, 2 * np.pi, n)
    kw = dict(theta1c=0.03, theta1s=-0.1, d1=0.1, d2=0.5, c0=0.1, zeta_beta=0.02, zeta_zeta=0.03, inertia=inertia)
    analytic = flap_lag(mu, 0.04, 0.2, **kw)
    reference = flap_lag(mu, 0.04, 0.2, jacobian="complex-step", **kw)
    assert analytic.jacobian_method == "analytic"
    r_star = aero.reverse_flow_radius(q[:, 0], q[:, 1], qd[:, 1], psi, mu, 0.04)
    inside = np.mean((r_star > 0) & (r_star < 1))
    if mu > 0:  # the moving split (and its boundary term) is exercised at many states
        assert inside > 0.2, f"reverse flow inside the blade at only {inside:.0%} of the states"
    for got, want, name in zip(analytic.jacobians(q, qd, psi), reference.jacobians(q, qd, psi), ("dg/dq", "dg/dq'")):
        err = np.max(np.abs(got - want)) / np.max(np.abs(want))
        assert err < 1e-12, f"{name}: relative difference {err:.2e}"


def test_full_inertia_matches_a_sympy_lagrange_derivation_and_truncation_is_second_order():
    sp = pytest.importorskip("sympy")
    t = sp.symbols("t")
    b, z = sp.Function("b")(t), sp.Function("z")(t)
    two_t = (1 - sp.sin(b) ** 2 * sp.cos(z) ** 2 + sp.cos(z) ** 2 * b.diff(t) ** 2 + z.diff(t) ** 2
             + 2 * sp.cos(z) * sp.sin(b) * sp.sin(z) * b.diff(t) + 2 * sp.cos(b) * z.diff(t))
    # kinetic energy from the rotation matrices: |d/dt x1|^2 with x1 = Rz(t) Ry(-b) Rz(z) e_x
    rz = lambda a: sp.Matrix([[sp.cos(a), -sp.sin(a), 0], [sp.sin(a), sp.cos(a), 0], [0, 0, 1]])
    ry = lambda a: sp.Matrix([[sp.cos(a), 0, sp.sin(a)], [0, 1, 0], [-sp.sin(a), 0, sp.cos(a)]])
    x1 = (rz(t) * ry(-b) * rz(z))[:, 0]
    assert sp.simplify((x1.diff(t).T * x1.diff(t))[0] - two_t) == 0
    lag = lambda qq: sp.diff(sp.diff(two_t / 2, qq.diff(t)), t) - sp.diff(two_t / 2, qq)
    nb, nz = 1.15, 1.4
    eq_b = lag(b) + (nb**2 - 1) * b
    eq_z = lag(z) + nz**2 * z
    syms = sp.symbols("B Z BD ZD BDD ZDD")
    sub = {b.diff(t, 2): syms[4], z.diff(t, 2): syms[5], b.diff(t): syms[2], z.diff(t): syms[3], b: syms[0], z: syms[1]}
    fb = sp.lambdify(syms, eq_b.subs(sub))
    fz = sp.lambdify(syms, eq_z.subs(sub))
    full = flap_lag(0.0, 0.0, 0.0, nu_beta=nb, nu_zeta=nz, gamma=1e-300, inertia="full")
    trunc = flap_lag(0.0, 0.0, 0.0, nu_beta=nb, nu_zeta=nz, gamma=1e-300)
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.3, 0.3, (5, 4))
    g = full.g(x[:, :2], x[:, 2:], np.zeros(5))
    for i in range(5):
        # M q'' + g = 0 with M = I: the Lagrange expressions at q'' = -g vanish (flap one per cos^2 zeta)
        args = (*x[i], -g[i, 0], -g[i, 1])
        assert abs(fb(*args)) < 1e-13 and abs(fz(*args)) < 1e-13
    diffs = [np.max(np.abs(full.g(e * x[:, :2], e * x[:, 2:], np.zeros(5)) - trunc.g(e * x[:, :2], e * x[:, 2:], np.zeros(5))))
             for e in (0.1, 0.05)]
    assert 6.0 < diffs[0] / diffs[1] < 10.0, f"truncation error ratio {diffs[0] / diffs[1]:.2f} (third order: 8)"


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"gamma": 0.0}, "gamma"),
        ({"gamma": -1.0}, "gamma"),
        ({"nu_beta": -0.1}, "nu_beta"),
        ({"nu_zeta": -0.1}, "nu_zeta"),
        ({"mu": -0.2}, "mu"),
        ({"a": 0.0}, "a"),
        ({"theta0": np.nan}, "theta0"),
        ({"inflow": np.inf}, "inflow"),
        ({"d0": np.nan}, "d0"),
        ({"zeta_zeta": -0.01}, "zeta_zeta"),
        ({"inertia": "exact"}, "inertia"),
        ({"jacobian": "finite-difference"}, "jacobian"),
    ],
)
def test_bad_input_raises_naming_the_argument(kwargs, name):
    args = dict(mu=0.2, inflow=0.03, theta0=0.1)
    args.update(kwargs)
    with pytest.raises(InputError, match=f"`{name}`"):
        flap_lag(**args)


def test_n_span_must_be_a_positive_count():
    with pytest.raises(InputError, match="n_span"):
        flap_lag(0.2, 0.03, 0.1, n_span=0)


def _hover():
    system = flap_lag(0.0, 0.05, 0.18, nu_zeta=1.4)
    eq = rn.periodic_fourier(system, 15)
    return system, eq


def test_hover_equilibrium_is_constant_and_multipliers_are_exp_2pi_s():
    system, eq = _hover()
    q = eq.q_nodes
    assert np.max(np.abs(q - q[0])) < 1e-13
    assert np.max(np.abs(eq.qdot_nodes)) < 1e-12
    jq, jv = system.jacobians(q[:1], np.zeros((1, 2)), np.zeros(1))
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-jq[0], -jv[0]]])
    s = np.linalg.eigvals(a)
    expected = np.exp(2 * np.pi * s)
    fl = rotortfe.floquet(linearized(system, eq), 4, 12)
    got = fl.multipliers
    err = max(np.min(np.abs(got - e)) for e in expected)
    assert err < 1e-8, f"multiplier error {err:.2e}"
    # real parts equal, imaginary parts modulo 1
    assert np.max(np.abs(np.sort(fl.exponents.real) - np.sort(s.real))) < 1e-8
    frac = lambda x: np.sort(np.mod(x + 0.5, 1.0) - 0.5)
    assert np.max(np.abs(frac(fl.exponents.imag) - frac(s.imag))) < 1e-8
    # and the shooting reference agrees too
    sh = rn.periodic_shooting(system, guess=eq.x0)
    err = max(np.min(np.abs(sh.multipliers - e)) for e in expected)
    assert err < 1e-9


@needs_tfe
def test_hover_with_the_finite_element_solution():
    system, eq = _hover()
    fe = rotortfe.periodic(system, 4, 8)
    assert np.max(np.abs(fe.q(PSI) - eq.q(PSI))) < 1e-10
    lin = rotortfe.linearize(system, fe)
    jq, jv = system.jacobians(eq.q_nodes[:1], np.zeros((1, 2)), np.zeros(1))
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-jq[0], -jv[0]]])
    expected = np.exp(2 * np.pi * np.linalg.eigvals(a))
    fl = rotortfe.floquet(lin, 4, 12)
    err = max(np.min(np.abs(fl.multipliers - e)) for e in expected)
    assert err < 1e-8, f"multiplier error {err:.2e}"


@pytest.fixture(scope="module")
def forward_reference():
    system = flap_lag(nu_zeta=0.7, **FORWARD)
    # the orbit is only finitely smooth in psi (reverse flow enters at the root, where
    # U_T = 0 at r = 0), so the Fourier reference needs many points: 255 give ~3e-9
    guess = rn.periodic_fourier(system, 255)
    return system, rn.periodic_shooting(system, guess=guess.x0), guess


def test_fourier_collocation_agrees_with_shooting_in_forward_flight(forward_reference):
    system, sh, fo = forward_reference
    psi = np.linspace(0, 2 * np.pi, 91)
    ref = sh.q(psi)
    err = np.max(np.abs(fo.q(psi) - ref)) / np.max(np.abs(ref))
    assert err < 1e-7, f"relative error {err:.2e}"
    # and the Floquet exponents of the Fourier orbit's linearization match the shooting monodromy
    fl = rotortfe.floquet(linearized(system, fo), 16, 10)
    assert np.max(np.abs(fl.exponents.real - sh.exponents.real)) < 1e-7


@needs_tfe
def test_finite_elements_agree_with_shooting_in_forward_flight(forward_reference):
    system, sh, _ = forward_reference
    fe = rotortfe.periodic(system, 16, 10)
    psi = np.linspace(0, 2 * np.pi, 91)
    ref = sh.q(psi)
    err = np.max(np.abs(fe.q(psi) - ref)) / np.max(np.abs(ref))
    assert err < 1e-7, f"periodic state relative error {err:.2e}"
    fl = rotortfe.floquet(rotortfe.linearize(system, fe), 16, 10)
    dre = np.max(np.abs(fl.exponents.real - sh.exponents.real))
    assert dre < 1e-7, f"Re eta error {dre:.2e}"


@needs_tfe
def test_levenberg_marquardt_and_newton_agree_and_newton_is_quadratic(forward_reference):
    system, _, _ = forward_reference
    newton = rotortfe.periodic(system, 8, 8, solver="newton")
    lm = rotortfe.periodic(system, 8, 8, solver="lm")
    psi = np.linspace(0, 2 * np.pi, 91)
    assert np.max(np.abs(newton.q(psi) - lm.q(psi))) < 1e-10
    hist = np.asarray(newton.residual_history, dtype=float)
    hist = hist[hist > 1e-13]
    assert hist.size >= 3, f"history {hist}"
    # quadratic: log r_(k+1) ~ 2 log r_k once in the basin
    orders = np.log(hist[2:]) / np.log(hist[1:-1])
    assert np.max(orders) > 1.7, f"residual history {hist}, orders {orders}"


def test_stability_study_labels_modes_and_resolves_frequencies_in_hover():
    from rotortfe.studies import flaplag as study

    point = study.stability(0.0, 0.7, "moment", nt=4, ns=10, backend="fourier", n_fourier=15)
    dofs = sorted(m["dof"] for m in point["modes"])
    assert dofs == ["flap", "flap", "lag", "lag"]
    tr = rotortfe.models.trim(0.0, 0.7, "moment", backend="fourier", n_fourier=15)
    jq, jv = tr.system.jacobians(tr.solution.q(np.zeros(1)), np.zeros((1, 2)), np.zeros(1))
    s = np.linalg.eigvals(np.block([[np.zeros((2, 2)), np.eye(2)], [-jq[0], -jv[0]]]))
    # frequencies resolved beyond modulo 1: the lag pair at +-0.70, the flap pair at +-1.10 per rev
    got = np.sort([m["frequency"] for m in point["modes"]])
    assert np.max(np.abs(got - np.sort(s.imag))) < 1e-8
    lag_s = s[np.argmin(np.abs(np.abs(s.imag) - 0.7))]
    assert point["lag"] == pytest.approx(lag_s.real, abs=1e-9)


def test_soft_vs_stiff_compares_the_largest_exponents():
    from rotortfe.studies.flaplag import soft_vs_stiff

    sweep = {"mu": [0.0, 0.2], "moment": {
        "0.7": {"lag": [-0.005, -0.003], "flap": [-0.3, -0.3], "max_real": [-0.005, -0.003]},
        "1.4": {"lag": [-0.001, -0.004], "flap": [-0.3, -0.3], "max_real": [-0.001, -0.004]}}}
    out = soft_vs_stiff(sweep)["moment"]
    assert out["margin"] == pytest.approx([0.004, -0.001])
    assert out["soft_more_stable"] is False


@pytest.mark.parametrize("inertia", ["truncated", "full"])
def test_fused_g_and_jacobian_equal_the_separate_ones(inertia):
    system = flap_lag(0.4, 0.04, 0.2, theta1s=-0.1, d1=0.1, d2=0.5, zeta_beta=0.02, inertia=inertia)
    assert system.g_and_jacobian is not None
    g, jq, jv = system.residual_and_jacobians(Q, QD, PSI)
    np.testing.assert_allclose(g, system.g(Q, QD, PSI), rtol=0, atol=1e-15)
    for got, want in zip((jq, jv), system.jacobians(Q, QD, PSI)):
        np.testing.assert_array_equal(got, want)
    assert flap_lag(0.4, 0.04, 0.2, jacobian="complex-step").g_and_jacobian is None


def test_stability_sweep_continues_along_mu_and_agrees_with_independent_points():
    from rotortfe.studies import flaplag as study

    mus = [0.1, 0.15, 0.2]
    sweep = study.stability_sweep(mus, (1.4,), ("propulsive",))
    for mu, point in zip(mus, sweep["propulsive"]["1.4"]["points"]):
        alone = study.stability(mu, 1.4, "propulsive", resolve_frequency=False)
        assert point["max_real"] == pytest.approx(alone["max_real"], abs=1e-8)
        for name, value in alone["controls"].items():
            assert point["controls"][name] == pytest.approx(value, abs=1e-8), name
    with pytest.raises(TypeError, match="`start` is chosen by stability_sweep"):
        study.stability_sweep(mus, (1.4,), ("propulsive",), start=None)


def test_continuation_costs_fewer_periodic_solves_than_independent_points_on_fine_steps(monkeypatch):
    """Backs stability_sweep's docstring: on fine mu steps each trim starts closer than its moment start."""
    import rotortfe.nonlinear as nonlinear
    from rotortfe.studies import flaplag as study

    solves = []
    plain = nonlinear.periodic_nonlinear

    def counted(*args, **kwargs):
        solves.append(1)
        return plain(*args, **kwargs)

    monkeypatch.setattr(nonlinear, "periodic_nonlinear", counted)
    mus = [0.30, 0.31, 0.32, 0.33, 0.34]
    study.stability_sweep(mus, (1.4,), ("propulsive",))
    continued = len(solves)
    solves.clear()
    for mu in mus:
        study.stability(mu, 1.4, "propulsive", resolve_frequency=False)
    assert continued < len(solves), (continued, len(solves))


def test_stability_sweep_takes_single_values_for_its_sequences():
    from rotortfe.studies import flaplag as study

    one = study.stability_sweep([0.0, 0.05], nu_zeta_values=1.4, trim_methods="moment")
    assert list(one) == ["mu", "moment"] and list(one["moment"]) == ["1.4"]


def test_every_dof_gets_one_pair_of_modes_where_coupling_is_strong():
    """gamma = 15, nu_zeta = 1.5: the lag pair's flap share rises above 1/2 with mu (0.60 at mu = 0.5).
    Labelling each mode by its largest share put all four modes under "flap" (lag = NaN) and the
    lag frequency, wound on the largest component, jumped from 1.52 to 0.54 per rev."""
    from rotortfe.studies import flaplag as study

    a, b = (study.stability(mu, 1.5, gamma=15.0) for mu in (0.4, 0.5))
    for point in (a, b):
        assert sorted(m["dof"] for m in point["modes"]) == ["flap", "flap", "lag", "lag"]
        assert np.isfinite(point["lag"]) and np.isfinite(point["flap"])
        assert point["max_real"] == max(point["lag"], point["flap"])
    lag = [[abs(m["frequency"]) for m in p["modes"] if m["dof"] == "lag"] for p in (a, b)]
    assert lag[0][0] == pytest.approx(lag[1][0], abs=0.05)  # one branch: 1.52 and 1.54 per rev
    assert min(m["share"] for m in b["modes"] if m["dof"] == "lag") < 0.5  # a continuation, not a dominance


def test_classify_modes_assigns_two_modes_per_dof_and_checks_its_input():
    from rotortfe.studies.flaplag import classify_modes

    # every mode dominated by dof 0, the pair (2, 3) least so: it is the "lag" pair
    vec = np.array([[1.0, 1.0, 0.6, 0.6], [0.1, 0.1, 0.4, 0.4], [0, 0, 0, 0], [0, 0, 0, 0]], dtype=complex)
    modes = classify_modes([-1 + 1j, -1 - 1j, -0.1 + 2j, -0.1 - 2j], vec)
    assert [m["dof"] for m in modes] == ["flap", "flap", "lag", "lag"]
    assert modes[2]["share"] == pytest.approx(0.4)
    with pytest.raises(InputError, match=r"`exponents` must have shape \(4,\)"):
        classify_modes([1, 2], np.eye(4))
    with pytest.raises(InputError, match="`eigenvectors` must have shape"):
        classify_modes([1, 2, 3, 4], np.eye(3))
    with pytest.raises(InputError, match="`names`"):
        classify_modes([1, 2, 3, 4], np.eye(4), names=("flap",))


def test_physically_meaningless_blade_and_study_arguments_are_refused_up_front():
    from rotortfe.models.trim import trim
    from rotortfe.studies import flaplag as study

    with pytest.raises(InputError, match=r"`nu_beta` must be >= 1.0"):
        flap_lag(0.3, 0.05, 0.1, nu_beta=0.5)  # a negative flap spring
    flap_lag(0.3, 0.05, 0.1, nu_beta=1.0)  # articulated, no hinge offset
    with pytest.raises(InputError, match=r"`d0` must be >= 0.0"):
        flap_lag(0.3, 0.05, 0.1, d0=-0.01)
    with pytest.raises(InputError, match=r"`solidity` must be <= 1.0"):
        trim(0.3, solidity=2.0)
    with pytest.raises(rotortfe.errors.InputTypeError, match="`resolve_frequency` must be True or False"):
        study.stability(0.3, 1.4, resolve_frequency="no")
    calls = []
    real = study._stability
    try:
        study._stability = lambda *a, **k: calls.append(a) or real(*a, **k)
        with pytest.raises(InputError, match=r"`mu_values` must be >= 0, got -0.1"):
            study.stability_sweep([0.3, 0.1, -0.1], nu_zeta_values=(0.7,), trim_methods=("moment",))
    finally:
        study._stability = real
    assert calls == []  # refused before the first trim
    sweep = {"mu": [0.0], "moment": {"1.0": {"max_real": [0.0], "lag": [0.0]}, "1.4": {"max_real": [0.0], "lag": [0.0]}}}
    with pytest.raises(InputError, match=r"no rotor with nu_zeta = 0.7 .*it has 1.0, 1.4"):
        study.soft_vs_stiff(sweep)


def test_a_trim_the_cold_start_misses_is_continued_from_hover():
    # the flap_lag_response notebook at mu_values=[0.6], nu_zeta_values=[2.0] (in its documented
    # range) died with the trim's ConvergenceError, whose advice (start=) a notebook user cannot take
    from rotortfe.errors import ConvergenceError
    from rotortfe.studies import flaplag

    with pytest.raises(ConvergenceError):
        rotortfe.models.trim(0.6, 2.0, "moment", nt=8, ns=8)
    r = flaplag.response(0.6, 2.0, "moment", nt=8, ns=8)
    tr = r["trim_result"]
    assert abs(tr.mu - 0.6) < 1e-15
    again = rotortfe.models.trim(0.6, 2.0, "moment", nt=8, ns=8, start=tr)  # a converged trim: it stays there
    assert abs(again.theta0 - tr.theta0) < 1e-8


def test_a_trim_continuation_that_stalls_names_where(monkeypatch):
    from rotortfe.errors import ConvergenceError
    from rotortfe.studies import flaplag

    calls = []

    def fake_trim(mu, nu_zeta, method, start=None, **kw):  # trims exist up to mu = 0.3 only
        calls.append(mu)
        if mu > 0.3 + 1e-12:
            raise ConvergenceError(f"fake: no trim at mu = {mu}")
        return type("FakeTrim", (), {"theta0": 0.1 + mu, "mu": mu})()

    monkeypatch.setattr(flaplag, "_trim", fake_trim)
    with pytest.raises(ConvergenceError, match=r"no moment trim found at mu = 0.5 for nu_zeta = 0.7: .*"
                                               r"reached mu = 0.3 \(collective theta0 = 0.4 rad\)"):
        flaplag.trim_continued(0.5, 0.7, "moment")
    # cold, hover, steps of 0.1, then halved from 0.3 until the step would drop below 0.01
    np.testing.assert_allclose(calls, [0.5, 0.0, 0.1, 0.2, 0.3, 0.4, 0.35, 0.325, 0.3125], rtol=0, atol=1e-12)


@pytest.mark.parametrize("mu, ct, f_over_a", [(0.0, 0.005, 0.01), (0.3, 0.005, 0.01), (2.2, 0.005, 0.01),
                                              (0.3, 5e-8, 0.01), (0.3, 0.005, 100.0)])
def test_moment_trim_inflow_solves_momentum_theory_wherever_the_inflow_lies(mu, ct, f_over_a):
    # a fixed bracket [1e-12, 10] had no sign change from mu = 2.15 on (inflow 10.6 at 2.2), for a small
    # C_T or a large f/A: brentq's raw ValueError came out of trim()
    from rotortfe.models.trim import moment_trim_inflow

    lam, alpha = moment_trim_inflow(mu, ct, f_over_a)
    assert lam > 0 and abs(np.tan(alpha) - 0.5 * f_over_a * mu**2 / ct) <= 1e-12 * max(1.0, np.tan(alpha))
    assert abs(lam - mu * np.tan(alpha) - ct / (2 * np.hypot(mu, lam))) <= 1e-12 * max(1.0, lam)
    with pytest.raises(InputError, match="`ct` must be > 0"):
        moment_trim_inflow(mu, 0.0, f_over_a)


def test_a_trim_beyond_the_models_range_raises_a_rotortfe_error():
    with pytest.raises(rotortfe.errors.ConvergenceError, match="mu = 2.2"):
        rotortfe.models.trim(2.2, method="moment")


def test_classify_modes_keeps_a_conjugate_pair_under_one_label():
    # nu_zeta = 0.3, mu = 0.6 (moment trim): a real mode took one of the two slots of a dof, and the
    # lag pair (-0.0475 -+ 0.387i) came out as "flap, 0.613/rev" and "lag, 0.387/rev"
    from rotortfe.studies.flaplag import classify_modes

    eta = [-0.05 + 0.4j, -0.05 - 0.4j, 0.03, -0.3]
    disp = np.array([[0.6, 0.6, 0.9, 0.45], [0.4, 0.4, 0.1, 0.55]], dtype=complex)  # flap, lag shares
    disp[:, 0] *= np.exp(0.3j)
    disp[:, 1] = np.conj(disp[:, 0])
    vec = np.vstack([disp, np.ones((2, 4))])
    modes = classify_modes(eta, vec)
    # the share-maximizing split put one pair member under each dof; joined, the pair goes where the
    # four labelled shares sum the most (lag: 0.8 + 0.9 + 0.45, against flap: 1.2 + 0.1 + 0.55)
    assert [m["dof"] for m in modes] == ["lag", "lag", "flap", "flap"]
    modes = classify_modes([-1 + 1j, -1 - 1j, -0.1 + 2j, -0.1 - 2j], np.vstack([np.diag([1.0, 1.0, 1.0, 1.0])[:2] + 0.1,
                                                                                 np.ones((2, 4))]))
    assert modes[0]["dof"] == modes[1]["dof"] and modes[2]["dof"] == modes[3]["dof"]
