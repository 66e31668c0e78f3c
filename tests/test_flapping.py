"""Tests of rotortfe.models.flapping (Eq. 49)."""

import numpy as np
import pytest

from rotortfe import LinearSystem
from rotortfe.errors import InputError, InputTypeError
from rotortfe.models import flapping

PSI = np.array([0.0, 0.3, 1.0, np.pi / 2, 2.5, 4.0, 2 * np.pi])

# non-default values so that every parameter shows in the comparison
PARAMS = dict(gamma=7.3, mu=0.35, theta=0.12, lambda_i=0.05, lambda_in=-0.02, nu_beta=1.3)


def hand_coefficients(psi, gamma, mu, theta, lambda_i, lambda_in, nu_beta):
    """Eq. (49) written out term by term, one psi at a time."""
    c, k, f = [], [], []
    for p in psi:
        c.append(gamma / 8 * (1 + 4 / 3 * mu * np.sin(p)))
        k.append(1 + gamma / 8 * (4 / 3 * mu * np.cos(p) + mu**2 * np.sin(2 * p)))
        f.append(
            gamma
            / 8
            * (
                theta * (1 + 8 / 3 * mu * np.sin(p) + 2 * mu**2 * np.sin(p) ** 2)
                + 4 / 3 * lambda_in
                - 1.46 * np.sqrt(nu_beta) * lambda_i * np.cos(p)
                + 2 * mu * lambda_in * np.sin(p)
            )
        )
    return np.array(c), np.array(k), np.array(f)


@pytest.mark.parametrize("params", [{}, PARAMS], ids=["paper", "other"])
def test_coefficients_match_hand_formulas(params):
    full = dict(gamma=5.0, mu=0.2, theta=0.2, lambda_i=0.04, lambda_in=-0.03, nu_beta=1.15)
    full.update(params)
    system = flapping(**params)
    c, k, f = hand_coefficients(PSI, **full)
    assert system.damping(PSI).shape == (PSI.size, 1, 1)
    assert system.stiffness(PSI).shape == (PSI.size, 1, 1)
    assert system.forcing(PSI).shape == (PSI.size, 1)
    np.testing.assert_allclose(system.damping(PSI)[:, 0, 0], c, rtol=1e-14)
    np.testing.assert_allclose(system.stiffness(PSI)[:, 0, 0], k, rtol=1e-14)
    np.testing.assert_allclose(system.forcing(PSI)[:, 0], f, rtol=1e-13, atol=1e-16)


def test_system_shape_and_period():
    system = flapping()
    assert isinstance(system, LinearSystem)
    assert system.nd == 1
    assert system.period == pytest.approx(2 * np.pi, rel=1e-15)
    np.testing.assert_array_equal(system.M, [[1.0]])
    assert not system.is_constant


def test_forcing_at_psi_zero_by_hand():
    # psi = 0: sin = 0, cos = 1 -> F = 5/8 (0.2 - 0.04 - 1.46 sqrt(1.15) 0.04)
    expected = 5 / 8 * (0.2 + 4 / 3 * (-0.03) - 1.46 * np.sqrt(1.15) * 0.04)
    assert flapping().forcing(np.zeros(1))[0, 0] == pytest.approx(expected, rel=1e-14)


def test_hover_coefficients_are_constant():
    system = flapping(gamma=11.2, mu=0.0)
    np.testing.assert_allclose(system.damping(PSI)[:, 0, 0], 11.2 / 8, rtol=1e-15)
    np.testing.assert_allclose(system.stiffness(PSI)[:, 0, 0], 1.0, rtol=1e-15)


def test_nu_beta_enters_only_the_forcing():
    a, b = flapping(nu_beta=1.0), flapping(nu_beta=2.0)
    np.testing.assert_array_equal(a.damping(PSI), b.damping(PSI))
    np.testing.assert_array_equal(a.stiffness(PSI), b.stiffness(PSI))
    diff = (b.forcing(PSI) - a.forcing(PSI))[:, 0]
    expected = -5 / 8 * 1.46 * 0.04 * (np.sqrt(2.0) - 1.0) * np.cos(PSI)
    np.testing.assert_allclose(diff, expected, rtol=1e-12, atol=1e-16)


@pytest.mark.parametrize(
    "name, value, error",
    [
        ("gamma", 0.0, InputError),
        ("gamma", -1.0, InputError),
        ("gamma", np.inf, InputError),
        ("gamma", np.nan, InputError),
        ("mu", -0.1, InputError),
        ("mu", np.inf, InputError),
        ("nu_beta", 0.0, InputError),
        ("nu_beta", -1.15, InputError),
        ("theta", np.nan, InputError),
        ("lambda_i", np.inf, InputError),
        ("lambda_in", -np.inf, InputError),
        ("theta", "0.2", InputTypeError),
        ("lambda_i", 1j, InputTypeError),
    ],
)
def test_bad_input_names_the_argument(name, value, error):
    with pytest.raises(error, match=f"`{name}`"):
        flapping(**{name: value})
