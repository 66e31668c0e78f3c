"""Result objects are immutable: frozen fields and read-only arrays, identity equality."""

import numpy as np
import pytest

import rotortfe as rt


def results():
    flap = rt.models.flapping()
    duffing = rt.NonlinearSystem(1.0, lambda q, qd, p: 0.1 * qd + q + 0.5 * q**3 - np.cos(p)[:, None])
    yield "periodic", rt.periodic(flap, 4, 8)
    yield "periodic(tol)", rt.periodic(flap, tol=1e-6)
    yield "floquet", rt.floquet(flap, 4, 8)
    yield "floquet(tol)", rt.floquet(flap, tol=1e-6)
    yield "march", rt.march(flap, [0.0], [0.0], 4, 8)
    yield "nonlinear periodic", rt.periodic(duffing, 8, 10)
    yield "nonlinear march", rt.march(duffing, [0.0], [0.0], 8, 10)
    yield "fourier", rt.reference.fourier_periodic(flap)
    yield "floquet_ivp", rt.reference.floquet_ivp(flap)


@pytest.mark.parametrize(("name", "result"), list(results()))
def test_results_cannot_be_changed_in_place(name, result):
    arrays = {k: v for k, v in vars(result).items() if isinstance(v, np.ndarray)}
    assert arrays, name
    for key, value in arrays.items():
        with pytest.raises(ValueError, match="read-only"):
            value[...] = 0
    with pytest.raises(AttributeError):
        result.period = 1.0
    assert result == result and hash(result) == hash(result)


def test_a_callers_array_stays_writable():
    from rotortfe.floquet import FloquetModes

    Phi = np.diag([0.5, 0.25])
    modes = FloquetModes(Phi, np.diag(Phi).astype(complex), np.zeros(2, complex), np.eye(2, dtype=complex), 2 * np.pi)
    Phi[0, 0] = 0.4  # the caller's array is not locked ...
    assert not modes.transition_matrix.flags.writeable  # ... the result's view is


def test_repr_is_one_short_line():
    """The dataclass repr printed every array (4 k characters for 8 elements, 7.6 k for a trim)."""
    r = rt.periodic(rt.models.flapping(), 8, 12)
    text = repr(r)
    assert len(text) < 600 and "\n" not in text
    assert text.startswith("PeriodicResult(") and "q_nodes=<float64 array (88, 1)>" in text
    assert f"q0=[{r.q0[0]:.6f}]" in text and "nt=8" in text and "method='structured'" in text
    big = rt.periodic(rt.models.flapping(), 64, 12)
    assert len(repr(big)) < len(text) + 20  # the shapes grow a digit, not the text
    adaptive = repr(rt.periodic(rt.models.flapping(), tol=1e-6))
    assert adaptive.startswith("AdaptivePeriodicResult(") and "trials=((1, 7," in adaptive
    fl = repr(rt.floquet(rt.models.flapping(), 8, 12))
    assert "exponents=[-0.3125-0.052315j, -0.3125+0.052315j]" in fl


def test_repr_of_a_trim_names_its_system_and_solution_by_type():
    t = rt.models.trim(0.3, 1.4, "propulsive")
    text = repr(t)
    assert len(text) < 1000 and "system=<NonlinearSystem>" in text and "solution=<NonlinearPeriodicResult>" in text


@pytest.mark.parametrize(("name", "result"), list(results()))
def test_every_result_has_a_short_repr(name, result):
    text = repr(result)
    assert len(text) < 1500 and "\n" not in text and text.startswith(type(result).__name__ + "("), (name, text)


@pytest.mark.parametrize(("name", "result"), list(results()))
def test_results_stay_read_only_through_pickle_and_copies(name, result):
    """Unpickling and deepcopy bypass __post_init__: results from worker processes came back writable."""
    import copy
    import pickle

    for other in (pickle.loads(pickle.dumps(result)), copy.deepcopy(result), copy.copy(result)):
        arrays = {k: v for k, v in vars(other).items() if isinstance(v, np.ndarray)}
        assert arrays.keys() == {k for k, v in vars(result).items() if isinstance(v, np.ndarray)}
        for key, value in arrays.items():
            assert np.array_equal(value, getattr(result, key)), (name, key)
            with pytest.raises(ValueError, match="read-only"):
                value[...] = 0


def test_repr_leaves_out_fields_declared_repr_false():
    r = rt.periodic(rt.models.flapping(), 4, 8)
    assert "element_nodes" not in repr(r) and "q_nodes" in repr(r)


def test_element_matrices_and_march_residual_histories_are_read_only():
    from rotortfe.element import element_matrices

    em = element_matrices(rt.models.flapping(), 4, 6)
    assert not em.B.flags.writeable and not em.f.flags.writeable
    g = lambda q, v, p: 0.2 * v + q + 0.5 * q**3 - 0.3 * np.cos(p)[:, None]  # noqa: E731
    m = rt.march(rt.NonlinearSystem([[1.0]], g), [0.1], [0.0], 4, 6)
    assert m.residual_history and all(not h.flags.writeable for h in m.residual_history)


@pytest.mark.parametrize("value, exc", [("a", rt.errors.InputTypeError), (float("nan"), rt.errors.InputError),
                                        (-1.0, rt.errors.InputError)])
def test_qdot_end_tol_is_checked(value, exc):
    r = rt.periodic(rt.models.flapping(), 4, 8)
    with pytest.raises(exc, match="`end_tol`"):
        r.qdot([0.1], end_tol=value)


def test_messages_name_the_argument_given():
    g = lambda q, v, p: 0.2 * v + q + 0.5 * q**3 - 0.3 * np.cos(p)[:, None]  # noqa: E731
    with pytest.raises(rt.errors.InputError, match="`newton_tol` must be > 0"):
        rt.periodic(rt.NonlinearSystem([[1.0]], g), 8, 12, newton_tol=0)
    with pytest.raises(rt.errors.InputError, match="`n_fourier` must be >= 3"):
        rt.models.trim(0.3, n_fourier=0, backend="fourier")
    with pytest.raises(rt.errors.InputError, match="`nq` must be >= ns - 1 = 7"):
        rt.periodic(rt.models.flapping(), 4, 8, nq=0)


def test_shooting_result_refuses_a_non_finite_psi():
    from rotortfe.reference_nonlinear import periodic_shooting

    g = lambda q, v, p: 0.2 * v + q + 0.5 * q**3 - 0.3 * np.cos(p)[:, None]  # noqa: E731
    sol = periodic_shooting(rt.NonlinearSystem([[1.0]], g))
    with pytest.raises(rt.errors.InputError, match="`psi`"):
        sol.q(np.nan)


def solutions():
    """Every kind of periodic solution object with q(psi) and qdot(psi)."""
    from rotortfe.reference_nonlinear import periodic_fourier, periodic_shooting

    flap = rt.models.flapping()
    duffing = rt.NonlinearSystem([[1.0]], lambda q, v, p: 0.2 * v + q + 0.5 * q**3 - 0.3 * np.cos(p)[:, None])
    yield "periodic", rt.periodic(flap, 4, 8)
    yield "nonlinear periodic", rt.periodic(duffing, 8, 10)
    yield "periodic_ivp", rt.reference.periodic_ivp(flap)
    yield "fourier_periodic", rt.reference.fourier_periodic(flap)
    yield "periodic_shooting", periodic_shooting(duffing)
    yield "periodic_fourier", periodic_fourier(duffing)


@pytest.mark.parametrize(("name", "sol"), list(solutions()))
def test_every_solution_takes_psi_alike(name, sol):
    for f in (sol.q, sol.qdot):
        assert f(0.3).shape == (1, 1) and f([0.1, 0.2, 0.3]).shape == (3, 1), name
        assert f([]).shape == (0, 1), name  # (periodic_shooting: numpy's "need at least one array to concatenate")
        np.testing.assert_allclose(f([0.3 + 2 * np.pi]), f([0.3]), atol=1e-9)
        with pytest.raises(rt.errors.InputError, match="`psi` must be a number or 1-dimensional"):
            f(np.zeros((2, 3)))  # (flattened by three of them, refused by the others)
        with pytest.raises(rt.errors.InputError, match="`psi` must be finite"):
            f([0.1, np.nan])  # (periodic_fourier returned NaN)
        with pytest.raises(rt.errors.InputTypeError, match="`psi`"):
            f(["a"])
