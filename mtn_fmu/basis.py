"""Multi-dimensional Taylor network (MTN) basis, equations (9)-(11) of Sun et al. (2023).

The MTN output is a weighted sum of all monomials of the inputs ``z = [z_1 .. z_n]``
of total degree at most ``t``:

.. math::

    O_{ut} = \\sum_{i=1}^{N(n,t)} w_i \\prod_{s=1}^{n} z_s^{\\lambda_{s,i}},
    \\qquad \\sum_s \\lambda_{s,i} \\le t, \\qquad N(n, t) = \\binom{n+t}{t}.

References
----------
Q. Sun, Y. Zhang, S. Wu, C. Zhang, X. Jiang, "Adaptive Multi-Dimensional Taylor Network
Tracking Control for a Class of Nonlinear Strict Feedback Systems", Appl. Sci. 13 (2023)
12864, Section 4.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from math import comb

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.errors import InputError

__all__ = ["MTNBasis", "exponent_table", "term_count"]


def term_count(n: int, t: int) -> int:
    """Number of MTN terms ``N(n, t) = C(n + t, t)``."""
    _check_order_degree(n, t)
    return comb(n + t, t)


def _check_order_degree(n: int, t: int) -> None:
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise InputError(f"order n must be an integer >= 1, got {n!r}")
    if not isinstance(t, (int, np.integer)) or isinstance(t, bool) or t < 0:
        raise InputError(f"degree t must be an integer >= 0, got {t!r}")


def exponent_table(n: int, t: int) -> NDArray[np.int64]:
    """Exponents ``lambda_{s,i}`` of every MTN term, shape ``(N(n, t), n)``.

    Rows are in the paper's order (11): graded by total degree, and within one degree
    in lexicographic order of the variables, so that
    ``eta = [1, z_1, .., z_n, z_1^2, z_1 z_2, .., z_n^t]``.
    """
    _check_order_degree(n, t)
    rows: list[tuple[int, ...]] = []
    for degree in range(t + 1):
        # combinations_with_replacement yields (0,0), (0,1), .. i.e. z1^2, z1 z2, ..
        for combo in itertools.combinations_with_replacement(range(n), degree):
            exps = [0] * n
            for var in combo:
                exps[var] += 1
            rows.append(tuple(exps))
    return np.array(rows, dtype=np.int64).reshape(len(rows), n)


@dataclass(frozen=True)
class MTNBasis:
    """The MTN regressor ``eta(z / scale)`` for order ``n`` and degree ``t``.

    Parameters
    ----------
    n : int
        Number of inputs (the system order).
    t : int
        Highest total degree of a monomial.
    scale : tuple of float, optional
        Per-input scale ``sigma_s``; the basis is evaluated at ``z_s / sigma_s`` so that
        badly scaled states (for the hydraulic plant ``z_3`` swings by hundreds while
        ``z_1 ~ 1``) give a well-conditioned regression. Defaults to ones.
    """

    n: int
    t: int
    scale: tuple[float, ...] | None = None
    exponents: NDArray[np.int64] = field(init=False, repr=False, compare=False)
    _inv_scale: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _recursion: tuple[tuple[int, int], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        exps = exponent_table(self.n, self.t)
        scale = (1.0,) * self.n if self.scale is None else tuple(float(s) for s in self.scale)
        if len(scale) != self.n:
            raise InputError(f"scale must have n = {self.n} entries, got {len(scale)}")
        if not all(np.isfinite(s) and s > 0 for s in scale):
            raise InputError(f"scale entries must be finite and > 0, got {scale}")
        object.__setattr__(self, "scale", scale)
        object.__setattr__(self, "exponents", exps)
        object.__setattr__(self, "_inv_scale", tuple(1.0 / s for s in scale))
        # Every term but the constant is an earlier term times one variable: the parent has
        # one power less of the last variable that occurs. Evaluation is then N-1 products.
        index = {tuple(row): i for i, row in enumerate(exps.tolist())}
        recursion = []
        for row in exps[1:].tolist():
            var = max(s for s, e in enumerate(row) if e)
            parent = list(row)
            parent[var] -= 1
            recursion.append((index[tuple(parent)], var))
        object.__setattr__(self, "_recursion", tuple(recursion))

    @property
    def size(self) -> int:
        """Number of terms ``N(n, t)``."""
        return int(self.exponents.shape[0])

    def scaled(self, z: NDArray[np.float64] | list[float]) -> list[float]:
        """The scaled inputs ``z_s / sigma_s`` of one point, as floats."""
        return [zi * si for zi, si in zip(z, self._inv_scale, strict=True)]

    def evaluate_scaled(self, zs: list[float]) -> list[float]:
        """``eta`` at one already-scaled point: the per-sample fast path (plain floats)."""
        eta = [1.0]
        append = eta.append
        for parent, var in self._recursion:
            append(eta[parent] * zs[var])
        return eta

    def evaluate(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """Evaluate ``eta(z / scale)``.

        Parameters
        ----------
        z : array_like, shape (n,) or (m, n)
            One point, or ``m`` points row by row.

        Returns
        -------
        ndarray, shape (N,) or (m, N)
        """
        zs = np.asarray(z, dtype=float) * np.asarray(self._inv_scale)
        if zs.shape[-1] != self.n:
            raise InputError(f"z must have n = {self.n} columns, got shape {zs.shape}")
        eta = np.empty((*zs.shape[:-1], self.size))
        eta[..., 0] = 1.0
        for k, (parent, var) in enumerate(self._recursion, start=1):
            eta[..., k] = eta[..., parent] * zs[..., var]
        return eta

    def labels(self, names: tuple[str, ...] | None = None) -> list[str]:
        """Human-readable monomials, e.g. ``['1', 'z1', 'z2', 'z1^2', 'z1*z2', ...]``."""
        names = names or tuple(f"z{s + 1}" for s in range(self.n))
        out = []
        for row in self.exponents:
            parts = [
                name if e == 1 else f"{name}^{e}" for name, e in zip(names, row, strict=True) if e
            ]
            out.append("*".join(parts) or "1")
        return out
