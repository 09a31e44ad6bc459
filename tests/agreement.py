"""Agreement between two implementations: what is guaranteed, and the tolerances.

Two kinds of agreement are asserted in this suite:

* **bit for bit** where the same code computes both sides on one machine: a state saved and
  restored, a serialised state round trip, FMI 2.0 against FMI 3.0 of the same C, a retune
  against a fresh instance, the same run twice. Those use ``np.array_equal`` / ``==``.
* **to a tolerance** across implementations (the C FMUs against the NumPy/SciPy core, the
  win64 binaries under Wine against linux64, one machine against another). Floating-point
  results there depend on the compiler's settings, on which BLAS kernel and which libm
  variant are picked at run time for the CPU, and on whether a product is fused: none of
  that is fixed by the code. :func:`assert_agrees` asserts a relative deviation against a
  :class:`Tolerance`, which carries the worst case measured across build variants and
  kernels (``python benchmarks/spread.py``, which runs these tests under each variant and
  collects what they measured) and the margin above it.

``MTN_FMU_SPREAD_LOG=<file>`` in the environment makes :func:`assert_agrees` append each
measurement (quantity, deviation, test) to that file as one JSON line: that is how
``benchmarks/spread.py`` reads the spread.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

#: Where :func:`assert_agrees` logs its measurements, if set.
SPREAD_LOG_ENV = "MTN_FMU_SPREAD_LOG"


@dataclass(frozen=True)
class Tolerance:
    """A cross-implementation tolerance and what it stands on.

    Attributes
    ----------
    limit : float
        The largest deviation allowed (relative to the scale of :func:`deviation`).
    measured : float
        The worst deviation measured over every variant of ``benchmarks/spread.py``.
    what : str
        What is compared, and why it differs at all.
    """

    limit: float
    measured: float
    what: str

    @property
    def margin(self) -> float:
        """``limit / measured``: how far above the measured spread the limit is."""
        return self.limit / self.measured if self.measured else float("inf")


#: Every cross-implementation tolerance of the suite, by quantity. ``measured`` is the worst
#: case over the build variants (gcc -O0/-O2/-O3, -march=native, FMA contraction, clang,
#: clang -O3 -march=native with FMA), the kernel variants (OpenBLAS core types Prescott,
#: Haswell, Zen, SkylakeX; NumPy without its X86_V3/V4 dispatch) and the win64 build under
#: Wine, printed by ``python benchmarks/spread.py`` on an AMD EPYC (where the release
#: build already differs from the Intel Xeons the suite was first written on). Each limit is
#: 100 times that or more (a CPU out of reach from here may round otherwise still), and far
#: below what a real change moves: one part in a million of ``control.k`` moves ``u`` by
#: about 1e-6 of its peak and ``y`` by 3e-9 (``tests/test_regress.py``), a wrong term of
#: the C code by orders of magnitude more.
TOLERANCES: dict[str, Tolerance] = {
    "observer": Tolerance(
        1e-7,
        1.3e-10,
        "the observer's outputs z_hat, the reference x_d, e and nu over a run, native "
        "against the Python core, each relative to its peak: the same operations in the same "
        "order, but the observer and prefilter matrices come from two matrix exponentials "
        "(SciPy's through the BLAS, the C Pade) and derivatives amplify their last bits",
    ),
    "estimator": Tolerance(
        1e-7,
        1.03e-10,
        "u, inv_b_hat, a_over_b_hat, w_norm over a run, native against the Python core (the "
        "least-squares law: the C Cholesky against LAPACK's dposv), relative to each "
        "output's peak; the weakly determined directions of W carry the rounding",
    ),
    "estimator_gradient": Tolerance(
        1e-9,
        3.7e-12,
        "the same with the paper's gradient law (a plain sum), relative to the peak",
    ),
    "state": Tolerance(
        1e-8,
        1.3e-11,
        "the whole controller state at the end of a run, native against the Python core, "
        "each block relative to the largest value it reached over the run (1.3e-11 under "
        "gcc's FMA contraction on an AMD EPYC, where 1e-9 left a margin of 76)",
    ),
    "plant": Tolerance(
        1e-12,
        3.2e-15,
        "the native hydraulic plant's state against HydraulicServo (the same ZOH matrices, "
        "SciPy's expm against the C Pade), relative to each state's peak",
    ),
    "expm": Tolerance(
        1e-7,
        3.3e-10,
        "the C Pade matrix exponential against scipy.linalg.expm, normwise relative: the "
        "plant's ZOH matrices and the prefilters of order <= 6 with w h <= 0.5",
    ),
    "expm_badly_scaled": Tolerance(
        1e-2,
        1.6e-5,
        "the same for the prefilters of order 7 and 8 or w h up to 5 (entries up to w^m h, "
        "1e24 at order 8: the two roundings of the same algorithm part by far more; a wrong "
        "Pade degree or scaling still errs by order 1)",
    ),
    "closed_loop_y": Tolerance(
        1e-10,
        3.6e-14,
        "y of a native closed loop (FMPy, libcosim) against the pure-Python loop, absolute "
        "(y peaks at 1); libcosim's loop measured 1.3e-13 on an Intel Xeon",
    ),
    "closed_loop": Tolerance(
        1e-10,
        2.5e-13,
        "the other recorded signals of a native closed loop against the pure-Python loop, "
        "relative to their peaks",
    ),
    "closed_loop_me": Tolerance(
        1e-9,
        0.0,
        "a closed loop with a Model Exchange plant (StopMass: impacts on a hard stop, stiff "
        "with tau = 1e-6) in the native loop (CVODE in C, Debian's SUNDIALS 6.4.1) against "
        "the Python loop (FMPy's CVODE, SUNDIALS 7), each signal relative to its peak: the "
        "same BDF steps, restarts and events; measured 0 under the release, fma-contract, O0 "
        "and clang-O3-native-fma builds of the loop (the same bits: its C only calls the FMU "
        "and CVODE, whose arithmetic those flags do not compile), the limit leaves room for "
        "another SUNDIALS release and stays far below the ME-against-CS difference of the "
        "model (8e-8)",
    ),
    "servo_plant_y": Tolerance(
        1e-9,
        1.2e-12,
        "y of a loop with the C servo plant of the tests (RK4 sub-steps) against the "
        "pure-Python loop (an exact ZOH plant), absolute: another model of the same plant",
    ),
    "windows_metrics": Tolerance(
        1e-10,
        5.2e-13,
        "RMSE, MAE and MAPE of the paper's unit step run by the C host, win64 under Wine "
        "against linux64, relative (MinGW-w64's libm rounds some pow/exp arguments otherwise)",
    ),
    "windows_final_y": Tolerance(
        1e-11,
        1.5e-14,
        "the final y of the same runs, absolute (y settles at 1)",
    ),
}


def deviation(actual: ArrayLike, expected: ArrayLike, scale: float | None = None) -> float:
    """``max |actual - expected| / scale``; ``scale`` defaults to ``max |expected|``
    (1 where that is 0)."""
    a = np.asarray(actual, dtype=float)
    b = np.asarray(expected, dtype=float)
    if a.shape != b.shape:
        raise AssertionError(f"shapes differ: {a.shape} against {b.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        same = np.array_equal(a, b, equal_nan=True)
        return 0.0 if same else float("inf")
    if scale is None:
        scale = float(np.max(np.abs(b))) if b.size else 0.0
    scale = scale or 1.0
    return float(np.max(np.abs(a - b))) / scale if a.size else 0.0


def assert_agrees(
    quantity: str,
    actual: ArrayLike,
    expected: ArrayLike,
    scale: float | None = None,
    label: str = "",
) -> float:
    """Assert that two implementations agree within ``TOLERANCES[quantity]``.

    Parameters
    ----------
    quantity : str
        A key of :data:`TOLERANCES`.
    actual, expected : array_like
        The two results (``expected`` from the reference implementation).
    scale : float, optional
        What the deviation is relative to (see :func:`deviation`).
    label : str
        Names the compared signal in the message and the log.

    Returns
    -------
    float
        The deviation.
    """
    tolerance = TOLERANCES[quantity]
    found = deviation(actual, expected, scale)
    log = os.environ.get(SPREAD_LOG_ENV)
    if log:
        record = {
            "quantity": quantity,
            "label": label,
            "deviation": found,
            "test": os.environ.get("PYTEST_CURRENT_TEST", "").split(" ")[0],
        }
        with open(log, "a", encoding="utf-8") as f:
            f.write(json.dumps(record) + "\n")
    assert found <= tolerance.limit, (
        f"{quantity} {label}: deviation {found:.3g} above the tolerance {tolerance.limit:g} "
        f"(measured spread {tolerance.measured:g}: {tolerance.what})"
    )
    return found
