"""The comparison approximators of ``1/B_n`` and ``A_n/B_n`` (algorithm notes, section 4).

The paper compares its MTN with a "BPNN controller" and an "RBF controller" without details.
Here everything else stays identical (observer, prefilter, filters, ``P``, ``Q``, ``S``,
control law, scaling) and only the regressor ``eta`` changes:

* :class:`RBFBasis`: a bias and Gaussian radial basis functions on a regular grid of the
  scaled inputs, :math:`\\phi_j(\\bar z) = \\exp(-|\\bar z - c_j|^2 / (2\\sigma^2))`; linear
  in its weights, so the composite law (43) applies unchanged.
* BPNN: a bias and ``H`` hidden neurons :math:`h_j = \\tanh(v_j^T \\bar z + b_j)`. The output
  layer is linear in ``W`` and follows the same law (43); the hidden layer learns by
  back-propagating the same tracking error ``nu`` through the control output
  :math:`W^T \\Phi`: :math:`\\dot v_j = \\Gamma_V \\bar\\nu\\, g_j (1 - h_j^2) \\bar z`,
  :math:`\\dot b_j = \\Gamma_V \\bar\\nu\\, g_j (1 - h_j^2)` with
  :math:`g_j = c_1 w_{1,j} + w_{2,j}` the sensitivity of :math:`W^T\\Phi` to :math:`h_j`
  (the same sign convention that makes ``W`` follow ``Phi nu``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.errors import InputError

__all__ = ["RBFBasis", "bpnn_features", "bpnn_initial_weights"]


@dataclass(frozen=True)
class RBFBasis:
    """Bias plus Gaussians centred on a ``centres^n`` grid over ``[-span, span]^n``."""

    n: int
    centres: int
    width: float = 1.0
    span: float = 1.5
    grid: tuple[tuple[float, ...], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (self.width > 0 and self.span > 0):
            raise InputError("RBF width and span must be > 0")
        axis = np.linspace(-self.span, self.span, self.centres) if self.centres > 1 else [0.0]
        grid = tuple(tuple(float(c) for c in p) for p in itertools.product(axis, repeat=self.n))
        object.__setattr__(self, "grid", grid)

    @property
    def size(self) -> int:
        return len(self.grid) + 1

    def evaluate_scaled(self, zs: list[float]) -> list[float]:
        """``[1, phi_1, .., phi_M]`` at one scaled point (plain floats)."""
        k = -0.5 / (self.width * self.width)
        out = [1.0]
        for centre in self.grid:
            d2 = 0.0
            for zi, ci in zip(zs, centre, strict=False):
                d = zi - ci
                d2 += d * d
            out.append(math.exp(k * d2))
        return out

    def evaluate(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """Vectorised: rows of points (already scaled) -> rows of features."""
        zs = np.atleast_2d(np.asarray(z, dtype=float))
        c = np.asarray(self.grid)
        d2 = ((zs[:, None, :] - c[None, :, :]) ** 2).sum(axis=2)
        phi = np.exp(-d2 / (2 * self.width**2))
        out = np.hstack([np.ones((zs.shape[0], 1)), phi])
        return out[0] if np.ndim(z) == 1 else out


def bpnn_initial_weights(n: int, hidden: int, scale: float, seed: int) -> NDArray[np.float64]:
    """Initial ``[V (hidden x n), b (hidden)]`` of the BPNN, reproducible from ``seed``."""
    rng = np.random.default_rng(seed)
    v = rng.normal(0.0, scale, size=(hidden, n))
    b = rng.normal(0.0, scale, size=hidden)
    return np.concatenate([v.ravel(), b])


def bpnn_features(
    zs: NDArray[np.float64], v: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``[1, tanh(V zs + b)]``."""
    out = np.empty(v.shape[0] + 1)
    out[0] = 1.0
    np.tanh(v @ zs + b, out=out[1:])
    return out
