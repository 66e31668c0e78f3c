"""rotortfe._validate: the shared argument checks and their messages."""

import numpy as np
import pytest

from rotortfe import _validate
from rotortfe.errors import InputError, InputTypeError


@pytest.mark.parametrize("value", [True, False, np.bool_(True)])
def test_count_rejects_bools_calling_them_bools(value):
    with pytest.raises(InputTypeError, match=rf"`nt` must be an integer, got the bool {bool(value)}\.$"):
        _validate.count(value, "nt")


def test_boolean_arrays_are_refused_like_boolean_scalars():
    """numpy calls True 1: M = [[True]] was a unit mass, a bool K(psi) a unit spring, without a word."""
    import rotortfe as rt

    with pytest.raises(InputTypeError, match=r"`M` must be array_like of numbers, got booleans \(dtype bool\)"):
        rt.LinearSystem(np.array([[True]]), 0.1, 1.0)
    with pytest.raises(InputTypeError, match=r"`K` must be array_like of numbers, got booleans"):
        rt.LinearSystem(1.0, 0.1, [[True]])
    s = rt.LinearSystem(1.0, 0.1, lambda psi: np.ones((psi.size, 1, 1), bool))
    with pytest.raises(InputTypeError, match=r"`K` must be a callable .*it returned booleans"):
        rt.periodic(s, 2, 4)
    with pytest.raises(InputTypeError, match=r"`q0` must be array_like of numbers, got booleans"):
        rt.march(rt.models.flapping(), [False], [0.0], 2, 4)
    assert _validate.array([1, 2], "x").dtype == float  # integers are numbers


def test_count_messages_for_floats_and_other_types():
    with pytest.raises(InputTypeError, match=r"got the float 4\.0; pass int\(4\.0\)"):
        _validate.count(4.0, "nt")
    with pytest.raises(InputTypeError, match="got str '3'"):
        _validate.count("3", "nt")
    with pytest.raises(InputError, match="`ns` must be >= 2"):
        _validate.count(1, "ns", minimum=2)
    assert _validate.count(np.int64(3), "nt") == 3


def test_outside_review_inputs_get_package_errors_naming_the_argument():
    # each of these raised a bare Python/numpy error, was silently ignored or taken as something else
    import rotortfe as rt

    b = rt.models.flapping()
    eq49 = lambda m: rt.models.flapping(gamma=11.2, mu=m)  # noqa: E731
    with pytest.raises(rt.errors.InputTypeError, match=r"`bracket\[0\]` must be a real number, got str"):
        rt.stability_boundary(eq49, ("1", "2"), nt=8, ns=12)  # float() took the strings
    with pytest.raises(rt.errors.InputTypeError, match="`max_revolutions` applies with until_periodic=True only"):
        rt.march(b, [0.0], [0.0], 4, 6, max_revolutions=3)  # was ignored
    for call in (lambda: rt.periodic(b, tol=1e-10, nq=3), lambda: rt.floquet(b, tol=1e-10, nq=22)):
        with pytest.raises(rt.errors.InputError, match=r"`nq` must be >= 23 with `tol`, got"):
            call()  # failed mid-search, naming an NS the caller never chose
    assert rt.periodic(b, tol=1e-8, nq=30).nq == 30
    with pytest.raises(rt.errors.InputError, match="coefficients of Eq. \\(49\\) overflow"):
        rt.models.flapping(mu=1e200)  # Python's OverflowError
    sol = rt.periodic(b, 4, 6)
    with pytest.raises(rt.errors.InputError, match="`psi` = 1e\\+300 is too far from 0"):
        sol.qdot([1e300])  # returned qdot(0) while q interpolated
    np.testing.assert_allclose(sol.q([2 * np.pi * 1e6]), sol.q([0.0]), atol=1e-9)


def test_empty_study_inputs_and_non_str_grid_keys_are_refused_alike():
    # critical_mu_curve([]) and convergence_table(nts=()) returned empty results where their siblings
    # refuse; a list-form sweep grid took the key 1, which then failed at every point
    import rotortfe as rt
    from rotortfe.studies.convergence import convergence_table
    from rotortfe.studies.stability import critical_mu_curve
    from rotortfe.sweep import grid_points

    with pytest.raises(InputError, match="`gammas` must hold at least one"):
        critical_mu_curve([])
    with pytest.raises(InputError, match="`nts` must hold at least one"):
        convergence_table("periodic", nts=())
    rows = convergence_table("periodic", nts=(n for n in (2, 4)), nss=[4], repeats=1)  # a generator is fine
    assert [r["NT"] for r in rows] == [2, 4]
    with pytest.raises(InputTypeError, match=r"`grid` point 0: keys must be parameter names \(str\), got 1"):
        grid_points([{1: 2}])
    with pytest.raises(InputTypeError, match="keys must be parameter names"):
        rt.sweep(abs, [{1: 2}], progress=False)
