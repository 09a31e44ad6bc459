"""The finite-time differentiator (8) with Livne-Levant discretisation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from mtn_fmu.differentiator import (
    differentiator_step,
    levant_gains,
    linear_observer,
    linear_observer_step,
    taylor_coefficients,
)

H = 1e-4


def test_gains_follow_levant_table():
    L = 1e8
    assert_allclose(
        levant_gains(3, L), [3.0 * L**0.25, 2.0 * L ** (1 / 3), 1.5 * L**0.5, 1.1 * L], rtol=1e-15
    )
    assert_allclose(levant_gains(1, 4.0), [1.5 * 2.0, 1.1 * 4.0])
    with pytest.raises(ValueError, match="bound L"):
        levant_gains(3, 0.0)
    with pytest.raises(ValueError, match="tabulated"):
        levant_gains(6, 1.0)


def test_taylor_terms():
    t = taylor_coefficients(3, 0.1)
    assert_allclose(t[0], [0.1**2 / 2, 0.1**3 / 6])
    assert_allclose(t[1], [0.1**2 / 2])
    assert t[2] == () and t[3] == ()
    assert taylor_coefficients(3, 0.1, enabled=False) == ((),) * 4


def test_linear_observer_poles_are_where_asked():
    """The predictor F = Phi - ell e_1^T of the (n+1)-integrator chain: its characteristic
    polynomial is (z - exp(-omega h))^(n+1), for every order (coefficients to 1e-12)."""
    for n in range(1, 6):
        f, _ = linear_observer(n, 2500.0, H)
        z0 = math.exp(-2500.0 * H)
        assert_allclose(np.poly(np.array(f)), np.poly([z0] * (n + 1)), rtol=0, atol=1e-12)


def test_linear_observer_is_exact_for_polynomials_of_degree_n():
    """The chain model holds any polynomial of degree <= n exactly: once the initial error
    has decayed (poles at exp(-0.25) per sample), the estimates are the derivatives."""
    c = (0.3, -2.0, 5.0, 7.0)  # y = c0 + c1 t + c2 t^2 + c3 t^3

    def derivs(t):
        return [
            c[0] + c[1] * t + c[2] * t**2 + c[3] * t**3,
            c[1] + 2 * c[2] * t + 3 * c[3] * t**2,
            2 * c[2] + 6 * c[3] * t,
            6 * c[3],
        ]

    f, g = linear_observer(3, 2500.0, H)
    z = [0.0] * 4
    for k in range(2000):
        z = linear_observer_step(z, derivs(k * H)[0], f, g)
    # to rounding: the gain of the third derivative is of order h^-3, which multiplies the
    # input's last bits (measured: 5.7e-9 relative)
    assert_allclose(z, derivs(2000 * H), rtol=1e-7, atol=1e-9)


def test_linear_observer_refuses_what_it_cannot_design():
    with pytest.raises(ValueError, match="1 <= n <= 5"):
        linear_observer(6, 100.0, H)
    with pytest.raises(ValueError, match="finite and > 0"):
        linear_observer(3, -1.0, H)


# Measured (``python -m examples.differentiator_accuracy`` prints docs/algorithm.md's table): the
# largest error over the second half relative to each derivative's peak. The linear
# observer is smooth: its figures hold to rounding. Levant's sign function turns a last-bit
# difference of libm's pow into a different chatter: its figures hold to LEVANT_REL.
LEVANT_REL = 0.05
ACCURACY = {
    ("levant", "sine"): (2.7e-09, 9.9e-07, 2.4e-04, 2.7e-02),
    ("linear", "sine"): (6.6e-08, 1.7e-05, 1.7e-03, 7.0e-02),
    ("levant", "hydraulic"): (5.9e-08, 1.0e-04, 1.7e-02),
    ("linear", "hydraulic"): (4.2e-08, 5.0e-05, 3.8e-03),
}


@pytest.mark.parametrize("key", list(ACCURACY), ids=lambda k: "-".join(k))
def test_accuracy_on_the_readme_signals(key):
    from examples.differentiator_accuracy import ROWS, relative_errors

    call = next(c for _, _, _, c in ROWS if (c["kind"], c["signal"]) == key)
    rel = relative_errors(**call)
    if key[0] == "levant":
        assert rel == pytest.approx(ACCURACY[key], rel=LEVANT_REL)
    else:  # the table's two significant digits, and the figures themselves to 1e-6
        assert [float(f"{v:.2g}") for v in rel] == pytest.approx(ACCURACY[key], rel=1e-9)
        assert rel == pytest.approx(_LINEAR_EXACT[key[1]], rel=1e-6)


_LINEAR_EXACT = {
    "sine": (6.6499985e-08, 1.7441101e-05, 1.7273554e-03, 6.9920579e-02),
    "hydraulic": (4.2307105e-08, 5.0154982e-05, 3.7723094e-03),
}


def test_taylor_terms_improve_the_first_derivative():
    w = 60.0

    def derivs(t):
        x = w * t
        e = math.exp(-x)
        return [
            1 - (1 + x + x * x / 2 + x**3 / 6) * e,
            w * x**3 / 6 * e,
            w * w * (x * x / 2 - x**3 / 6) * e,
            w**3 * (x - x * x + x**3 / 6) * e,
        ]

    def run(taylor):
        gains = levant_gains(3, 1e6)
        coeffs = taylor_coefficients(3, H, taylor)
        z, errors = [0.0] * 4, []
        for k in range(round(0.2 / H)):
            t = k * H
            true = derivs(t)
            if t >= 0.1:
                errors.append([abs(a - b) for a, b in zip(z, true, strict=True)])
            z = differentiator_step(z, true[0], gains, H, coeffs)
        return np.max(errors, axis=0)

    assert run(True)[1] < run(False)[1] / 2
