"""The observers of the chain ``z_1 .. z_{n+1}``: the finite-time (Levant) differentiator,
equation (8) of Sun et al. (2023), and a linear discrete-time differentiator.

The observer of order ``n`` keeps ``n + 1`` estimates ``z_hat_1 .. z_hat_{n+1}`` of
``y, y', .., y^(n)`` and runs, in the recursive form printed as (8),

.. math::

    \\dot{\\hat z}_i = v_i, \\quad
    v_1 = K_1 |y - \\hat z_1|^{n/(n+1)} \\operatorname{sign}(y - \\hat z_1) + \\hat z_2,

    v_i = K_i |v_{i-1} - \\hat z_i|^{(n-i+1)/(n-i+2)}
          \\operatorname{sign}(v_{i-1} - \\hat z_i) + \\hat z_{i+1}, \\quad i = 2..n,

    \\dot{\\hat z}_{n+1} = K_{n+1} \\operatorname{sign}(v_n - \\hat z_{n+1}).

With ``L`` a bound on ``|y^(n+1)|`` the usual gains are
``K_i = lambda_{n+1-i} L^{1/(n+2-i)}`` with ``lambda = (1.1, 1.5, 2, 3, 5, 8, ..)``
[Levant 2003].

Discretisation
--------------
Plain explicit Euler of a homogeneous differentiator loses its accuracy order: the
integrator chain itself is then only first-order accurate. We use the discretisation of
Livne and Levant (2014), which adds the Taylor terms of the chain,

.. math::

    \\hat z_i(k+1) = \\hat z_i(k) + h\\, v_i(k)
        + \\sum_{j=2}^{n+1-i} \\frac{h^j}{j!} \\hat z_{i+j}(k),
    \\qquad \\hat z_{n+1}(k+1) = \\hat z_{n+1}(k) + h\\, v_{n+1}(k),

one update per sample, evaluated at the newest measurement. This keeps the asymptotic
accuracy of the continuous differentiator,
``|z_hat_i - y^(i-1)| <= mu_i L h^(n+2-i)``, without sub-steps. The estimate for the
sample time ``t_k`` is the state predicted at the previous sample from the measurements
up to ``t_{k-1}``; the measurement ``y_k`` enters the prediction for ``t_{k+1}``.

Linear discrete-time differentiator
----------------------------------
The default observer (``differentiator.kind = "linear"``) is the linear observer of the same
chain, designed in discrete time: with the exact transition matrix of ``n + 1`` integrators,
``Phi_ij = h^(j-i) / (j-i)!``, the one-step predictor

.. math::

    \\hat z(k+1) = \\Phi \\hat z(k) + \\ell \\,(y_k - \\hat z_1(k)) = F \\hat z(k) + \\ell y_k

has all ``n + 1`` poles at ``exp(-omega h)`` (``omega = differentiator.bandwidth``): the
discrete counterpart of a high-gain observer with a repeated pole at ``-omega``. It is
smooth (no sign function), so its output is a continuous function of its input: no sampling
chatter, and a last-bit difference of the input stays a last-bit difference. It is exact
for polynomial signals of degree ``<= n``; its error on other signals is of order
``(w / omega)^(n+1)`` at frequency ``w``. The gain ``ell`` comes in closed form from
Ackermann's formula, :func:`linear_observer`.

References
----------
A. Levant, "Higher-order sliding modes, differentiation and output-feedback control",
Int. J. Control 76 (2003) 924-941.
M. Livne, A. Levant, "Proper discretization of homogeneous differentiators",
Automatica 50 (2014) 2007-2014.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from operator import mul

from mtn_fmu.errors import InputError

__all__ = [
    "LEVANT_LAMBDAS",
    "differentiator_step",
    "levant_gains",
    "linear_observer",
    "linear_observer_step",
    "taylor_coefficients",
]

#: Levant's gain sequence ``lambda_0, lambda_1, ..`` for orders up to 5 [Levant 2003].
LEVANT_LAMBDAS: tuple[float, ...] = (1.1, 1.5, 2.0, 3.0, 5.0, 8.0)


def levant_gains(n: int, lipschitz: float) -> tuple[float, ...]:
    """Gains ``K_1 .. K_{n+1}`` of (8) from the bound ``L >= |y^(n+1)|``.

    ``K_i = lambda_{n+1-i} L^{1/(n+2-i)}``; orders ``n <= 5`` are covered by Levant's table.
    """
    if n < 1 or n >= len(LEVANT_LAMBDAS):
        raise InputError(f"Levant gains are tabulated for 1 <= n <= {len(LEVANT_LAMBDAS) - 1}")
    if not (math.isfinite(lipschitz) and lipschitz > 0):
        raise InputError(f"differentiator bound L must be finite and > 0, got {lipschitz!r}")
    return tuple(
        LEVANT_LAMBDAS[n + 1 - i] * lipschitz ** (1.0 / (n + 2 - i)) for i in range(1, n + 2)
    )


def taylor_coefficients(n: int, h: float, enabled: bool = True) -> tuple[tuple[float, ...], ...]:
    """For each ``i`` (0-based), the weights ``h^j / j!`` of ``z_hat_{i+j}``, ``j >= 2``."""
    if not enabled:
        return tuple(() for _ in range(n + 1))
    return tuple(tuple(h**j / math.factorial(j) for j in range(2, n + 1 - i)) for i in range(n + 1))


def _exponents(m: int) -> tuple[float, ...]:
    """The powers ``(m - i) / (m - i + 1)``, ``i = 0 .. m - 1``, of the recursive form (8)."""
    return tuple((m - i) / (m - i + 1) for i in range(m))


_EXPONENTS = {m: _exponents(m) for m in range(1, len(LEVANT_LAMBDAS))}


def differentiator_step(
    z: list[float],
    y: float,
    gains: Sequence[float],
    h: float,
    taylor: Sequence[Sequence[float]],
) -> list[float]:
    """Advance the estimates ``z = [z_hat_1 .. z_hat_{n+1}]`` by one sample.

    Parameters
    ----------
    z : list of float
        Current estimates for the sample time ``t_k``.
    y : float
        Measurement ``y(t_k)``.
    gains : sequence of float
        ``K_1 .. K_{n+1}``.
    h : float
        Sample time.
    taylor : sequence of sequences
        From :func:`taylor_coefficients`.

    Returns
    -------
    list of float
        Estimates for ``t_{k+1}``.
    """
    m = len(z) - 1  # the differentiator order n
    exponents = _EXPONENTS.get(m) or _exponents(m)
    out = []
    target = y
    for i in range(m):
        zi = z[i]
        err = target - zi
        # |err|^p sign(err) with the exponents of (8); an exact zero stays zero
        if err > 0.0:
            v = gains[i] * err ** exponents[i] + z[i + 1]
        elif err < 0.0:
            v = z[i + 1] - gains[i] * (-err) ** exponents[i]
        else:
            v = z[i + 1]
        acc = zi + h * v
        for j, c in enumerate(taylor[i], start=i + 2):
            acc += c * z[j]
        out.append(acc)
        target = v
    err = target - z[m]
    out.append(z[m] + (h * gains[m] if err > 0.0 else -h * gains[m] if err < 0.0 else 0.0))
    return out


def _stirling_first(m: int) -> list[int]:
    """Signed Stirling numbers of the first kind ``s(m, j)``, ``j = 0 .. m``: the
    coefficients of the falling factorial ``t (t - 1) .. (t - m + 1)``."""
    coeffs = [1]
    for r in range(m):
        # multiply by (t - r)
        nxt = [0] * (len(coeffs) + 1)
        for j, c in enumerate(coeffs):
            nxt[j + 1] += c
            nxt[j] -= r * c
        coeffs = nxt
    return coeffs


def linear_observer(
    n: int, bandwidth: float, h: float
) -> tuple[tuple[tuple[float, ...], ...], tuple[float, ...]]:
    """``(F, ell)`` of the linear discrete-time differentiator of order ``n``.

    The predictor ``z(k+1) = F z(k) + ell y_k`` with ``F = Phi - ell e_1^T`` observes the
    ``n + 1`` integrators with all poles at ``z_0 = exp(-bandwidth h)``. By Ackermann's
    formula ``ell = p(Phi) O^{-1} e_{n+1}``, with ``p(z) = (z - z_0)^(n+1)`` and the
    observability matrix ``O_kj = (k h)^j / j!``. ``O`` is a Vandermonde matrix in the
    nodes ``0 .. n`` times ``diag(h^j / j!)``; the last column of the inverse Vandermonde
    is the falling factorial's coefficients ``s(n, j) / n!``, so

    .. math::

        \\ell_i = h^{-i} \\sum_{k=0}^{n+1} c_k \\sum_{j=i}^{n} k^{j-i}
                  \\frac{s(n, j)\\, j!}{(j-i)!\\, n!},
        \\qquad c_k = \\binom{n+1}{k} (-z_0)^{n+1-k}

    (indices from 0). Plain loops in a fixed order: the native FMU computes the same
    numbers with the same operations.
    """
    if n < 1 or n >= len(LEVANT_LAMBDAS):
        raise InputError(
            f"the linear observer is implemented for 1 <= n <= {len(LEVANT_LAMBDAS) - 1}"
        )
    if not (math.isfinite(bandwidth) and bandwidth > 0 and math.isfinite(h) and h > 0):
        raise InputError(f"bandwidth and h must be finite and > 0, got {bandwidth!r}, {h!r}")
    m = n + 1
    z0 = math.exp(-bandwidth * h)
    c = [math.comb(m, k) * (-z0) ** (m - k) for k in range(m + 1)]
    stirling = _stirling_first(n)
    n_fact = math.factorial(n)
    gain = []
    for i in range(m):
        g = 0.0
        for k in range(m + 1):
            inner = 0.0
            for j in range(i, m):
                weight = stirling[j] * math.factorial(j) / (math.factorial(j - i) * n_fact)
                inner += float(k ** (j - i)) * weight
            g += c[k] * inner
        gain.append(g / h**i)
    rows = []
    for i in range(m):
        row = [0.0] * m
        for j in range(i, m):
            row[j] = h ** (j - i) / math.factorial(j - i)
        row[0] -= gain[i]
        rows.append(tuple(row))
    return tuple(rows), tuple(gain)


def linear_observer_step(
    z: list[float], y: float, f: Sequence[Sequence[float]], gain: Sequence[float]
) -> list[float]:
    """``F z + ell y``: the estimates for ``t_{k+1}`` from those for ``t_k`` and ``y(t_k)``."""
    return [sum(map(mul, row, z), g * y) for row, g in zip(f, gain, strict=True)]
