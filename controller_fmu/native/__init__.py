"""Native (C99) FMUs of the MTN controller and the hydraulic plant: no Python in the host.

See :mod:`controller_fmu.native.build` (``build_native_fmus``) and the C sources in
``controller_fmu/native/src``.
"""

from __future__ import annotations

from typing import Any

__all__ = ["build_native_fmus", "native_fmu_name"]


def __getattr__(name: str) -> Any:
    # imported on first use, so that ``python -m controller_fmu.native.build`` runs the
    # module once (an eager import here makes runpy warn that it is already imported)
    if name in __all__:
        from controller_fmu.native import build

        return getattr(build, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
