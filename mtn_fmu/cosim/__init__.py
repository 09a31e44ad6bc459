"""Running FMUs: the tools layer's runner and masters, above the FMU plumbing.

- :mod:`mtn_fmu.cosim.loader`: the one FMU loader (check, extract, instantiate, typed start
  values; FMI 2.0 and 3.0);
- :mod:`mtn_fmu.cosim.runner`: :func:`cosimulate`, the controller against a plant FMU
  (Gauss-Seidel, fixed communication points ``t_k = t_0 + k H``), and its result;
- :mod:`mtn_fmu.cosim.native_loop`: the same loop in C, over the FMUs' own FMI functions;
- :mod:`mtn_fmu.cosim.ssp`: the loop as an SSP 1.0 file;
- :mod:`mtn_fmu.cosim.libcosim`: the loop under OSP libcosim (a third-party master).
"""

from mtn_fmu.cosim.loader import FmuLoadError
from mtn_fmu.cosim.runner import LOOPS, CosimulationError, CosimulationResult, cosimulate

__all__ = ["LOOPS", "CosimulationError", "CosimulationResult", "FmuLoadError", "cosimulate"]
