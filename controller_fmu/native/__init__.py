"""Native (C99) FMUs of the MTN controller and the hydraulic plant: no Python in the host.

:mod:`~controller_fmu.native.toolchain` (platforms, compilers),
:mod:`~controller_fmu.native.generate` (a :class:`~controller_fmu.native.generate.NativeModel`'s
sources, header and model descriptions) and :mod:`~controller_fmu.native.build` (one FMU);
the C sources in ``controller_fmu/native/src``. Every native FMU of the project is built by
:func:`mtn_fmu.build.build_native_fmus` (``python -m mtn_fmu.build``).
"""
