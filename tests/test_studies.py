"""Argument checks of the studies helpers (rotortfe.studies): a bad argument is named at once.

Found by a helper's probe: each raised a raw numpy/Python error, or ran every point of a grid
through the process pool before coming back as NaN, or (convergence_table of a 2-DOF system)
returned a wrong number silently.
"""

import numpy as np
import pytest

import rotortfe as rt
from rotortfe.errors import InputError, InputTypeError
from rotortfe.models.synthetic import blade_chain
from rotortfe.studies import beyond, convergence, stability, stability_map


@pytest.mark.parametrize("call, error, message", [
    # the velocity column compared q' of DOF 0 with q of DOF 1 (108.9 % for a true 5.2 %)
    (lambda: convergence.convergence_table("periodic", blade_chain(2), nts=(2,), nss=(4,), repeats=1),
     InputError, "1-DOF system .*ND = 2"),
    (lambda: convergence.convergence_table("periodic", nts=2, repeats=1), InputTypeError, "`nts` must be a sequence"),
    (lambda: convergence.convergence_table("periodic", nts=(2,), nss=(4,), exact=[1.0], repeats=1),
     InputError, r"`exact` must have shape \(2,\)"),
    (lambda: convergence.compare_with_paper([], "table3"), InputError, "`table` must be one of 'table1_marching'"),
    (lambda: stability_map.stability_map([0.1], [5.0], nt=0), InputError, "`nt` must be >= 1"),
    (lambda: stability_map.stability_map([[0.1]], [5.0]), InputError, r"`mus` must have shape \(n,\)"),
    (lambda: stability_map.stability_map("a", [5.0]), InputTypeError, "`mus` must be array_like of numbers"),
    (lambda: stability_map.stability_map([], [5.0]), InputError, "`mus` and `gammas` must each hold"),
    (lambda: stability_map.stability_map([0.1], [-1.0]), InputError, "`gammas` must be > 0"),
    (lambda: stability.flapping_exponents([]), InputError, "`mus` must hold at least one"),
    (lambda: stability.flapping_exponents([-0.1]), InputError, "`mus` must be >= 0"),
    (lambda: beyond.growth_exponent([1], [1]), InputError, "two sizes or more"),
    (lambda: beyond.growth_exponent([1, 2], [1]), InputError, "same length"),
    (lambda: beyond.growth_exponent([0, 2], [1, 2]), InputError, "`x` must be > 0"),
    (lambda: beyond.estimate_effectivity(rt.models.flapping(), ns_range=(8, 6)), InputError, "lo <= hi"),
    (lambda: beyond.estimate_effectivity(rt.models.flapping(), ns_range=(5, 6, 7)), InputError, "a pair"),
    (lambda: beyond.work_precision(blade_chain(2)), InputError, "1-DOF systems"),
    (lambda: beyond.scaling(nts=10), InputError, "`nts` must be a sequence"),
])
def test_bad_study_arguments_are_named(call, error, message):
    with pytest.raises(error, match=message):
        call()


def test_a_scalar_grid_of_the_stability_map_is_one_point():
    out = stability_map.stability_map(0.0, 5.0)  # hover: max Re eta = -gamma/16
    assert out["max_real"].shape == (1, 1)
    assert out["max_real"][0, 0] == pytest.approx(-5.0 / 16, abs=1e-9)
    assert growth_is_float(beyond.growth_exponent([10, 100], [1.0, 10.0]))


def growth_is_float(x):
    return isinstance(x, float) and x == pytest.approx(1.0)


def test_estimate_effectivity_returns_plain_floats():
    rows = beyond.estimate_effectivity(rt.models.flapping(), nts=(1,), ns_range=(6, 6))
    assert all(type(v) is float for k, v in rows[0].items() if k not in ("nt", "ns"))
    assert np.isfinite(rows[0]["periodic_estimate"])


def test_flaplag_stability_continues_the_trim_where_a_cold_start_fails():
    # nu_zeta = 1 (the 1/rev lag resonance) at mu = 0.4: the cold trim fails; response() continued it
    # from hover, stability() raised
    from rotortfe.studies import flaplag

    point = flaplag.stability(0.4, 1.0, resolve_frequency=False)
    continued = flaplag.trim_continued(0.4, 1.0)
    assert abs(point["controls"]["theta0"] - continued.theta0) < 1e-8 and point["max_real"] < 0
    swept = flaplag.stability_sweep([0.3, 0.4], (1.0,), ("propulsive",))["propulsive"]["1.0"]["max_real"]
    assert len(swept) == 2 and abs(swept[1] - point["max_real"]) < 1e-8


def test_a_start_given_to_the_continued_trim_is_used_not_passed_twice():
    # (response(0.4, 1.0, start=hover) raised "trim() got multiple values for keyword argument
    # 'start'" once the cold start had failed: the start went on to the continuation's trims too)
    from rotortfe.studies import flaplag

    hover = rt.models.trim(0.0, 1.0)
    given = flaplag.response(0.4, 1.0, start=hover)
    assert abs(given["controls"]["theta0"] - flaplag.trim_continued(0.4, 1.0).theta0) < 1e-8


def test_the_flap_exponents_lock_part_and_lock_again_as_the_flapping_chapter_says():
    # book/flapping_stability (gamma = 11.2): locked at 1/2 per rev from mu ~ 0.36 to 0.87, a complex pair
    # with both real parts at -gamma/16 between 0.87 and 0.99, locked at 0 from 0.99 on
    def exponents(mu):
        return rt.floquet(rt.models.flapping(gamma=11.2, mu=mu), 8, 12).exponents

    for mu, imag in ((0.3, None), (0.6, 0.5), (0.93, None), (1.05, 0.0)):
        eta = exponents(mu)
        if imag is None:  # a complex pair, damped at -gamma/16
            np.testing.assert_allclose(eta.real, -11.2 / 16, atol=1e-9)
            assert abs(eta[0].imag) not in (0.0, 0.5)
        else:  # locked: one imaginary part, the real parts split
            np.testing.assert_allclose(np.abs(eta.imag), imag, atol=1e-9)
            assert eta[0].real - eta[1].real > 0.1


def test_the_soft_rotor_of_the_flap_lag_stability_prose():
    # book/flap_lag_stability: nu_zeta = 0.3 in moment trim, flap-labelled exponent -0.23 at mu = 0.5 and
    # -0.040 at 0.58, level with the lag mode's -0.037; no (cold) trim at mu = 0.6
    from rotortfe.studies import flaplag

    at = {mu: flaplag.stability(mu, 0.3, "moment", nt=16, resolve_frequency=False) for mu in (0.5, 0.58)}
    assert abs(at[0.5]["flap"] - (-0.23)) < 0.005 and abs(at[0.5]["lag"] - (-0.013)) < 0.001
    assert abs(at[0.58]["flap"] - (-0.040)) < 0.0005 and abs(at[0.58]["lag"] - (-0.037)) < 0.0005
    with pytest.raises(rt.errors.ConvergenceError, match="mu = 0.6"):
        rt.models.trim(0.6, 0.3, "moment")


def test_soft_vs_stiff_refuses_what_is_not_a_sweep():
    from rotortfe.studies import flaplag

    with pytest.raises(rt.errors.InputTypeError, match="`sweep` must be the result of stability_sweep"):
        flaplag.soft_vs_stiff({"moment": 3})  # (a raw TypeError)


def test_measured_meshes_leaves_out_only_the_unresolved_mesh_warnings():
    import warnings

    from rotortfe.studies.convergence import measured_meshes

    s = rt.LinearSystem(1.0, 0.1, 1.0, lambda p: np.cos(8 * p)[:, None])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with measured_meshes():
            rt.periodic(s, 2, 6)  # the data are not resolved
            fast = rt.LinearSystem(1.0, 0.01, lambda p: (400 + 6 * np.cos(2 * p)).reshape(-1, 1, 1), period=np.pi)
            assert rt.floquet(fast, 4, 8).stable  # nor the oscillation (a spurious instability would still warn)
            rt.floquet(rt.LinearSystem(np.eye(2), np.diag([0.1, 300.0]), np.eye(2)), 4, 8)  # nor a fast decay
            with pytest.raises(rt.errors.AccuracyWarning, match="near 1"):
                rt.periodic(rt.LinearSystem(1.0, 0.0, 4.0, lambda p: np.cos(2 * p)[:, None]), 4, 8)  # resonance passes
    with pytest.warns(rt.errors.AccuracyWarning, match="does not resolve the data"):
        rt.periodic(s, 2, 6)  # outside the context, as before
