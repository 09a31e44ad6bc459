"""The native binaries' targets and compilers: platforms, toolchains, compiler flags.

The binaries are compiled from C99 (libm only) with the FMI headers FMPy ships
(:func:`fmi_headers`), one per :class:`Platform`: ``linux64`` with the system C compiler
(``cc``), ``win64`` with the MinGW-w64 cross compiler (``x86_64-w64-mingw32-gcc``, Debian's
``gcc-mingw-w64-x86-64``). By default every platform whose compiler is present is built
(:func:`select_platforms`). :func:`compile_library` compiles a shared library (an FMU's
binary, the loop library) or an executable (a fuzzer), :func:`compile_host` the C
co-simulation master of the tests; the sanitised builds take clang
(:func:`sanitizer_compiler`, :func:`asan_runtime`).

What is compiled is laid out by :mod:`controller_fmu.native.generate`; the FMUs are
assembled by :mod:`controller_fmu.native.build`.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import shutil
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import fmpy

from mtn_fmu.errors import InputError, RunError

__all__ = [
    "BUILD_VARIANTS",
    "BUILD_VARIANT_ENV",
    "CFLAGS",
    "HOST_SOURCE",
    "LINUX64",
    "LOOP_SOURCE",
    "PLATFORMS",
    "SANITIZER_FLAGS",
    "WIN64",
    "Platform",
    "ToolchainMissingError",
    "add_platforms_option",
    "asan_runtime",
    "compile_host",
    "compile_library",
    "compile_loop_library",
    "fmi_headers",
    "parse_platforms",
    "platform_report",
    "sanitizer_compiler",
    "select_platforms",
]

#: The C co-simulation master of the tests (no Python in its process).
HOST_SOURCE = Path(__file__).resolve().parent / "host" / "fmu_host.c"

#: The communication loop of :func:`mtn_fmu.cosim.cosimulate` in C, a shared library
#: loaded by :mod:`mtn_fmu.cosim.native_loop`.
LOOP_SOURCE = Path(__file__).resolve().parent / "host" / "cosim_loop.c"

#: Compiler flags. ``-ffp-contract=off``: no fused multiply-add unless written (the
#: evaluation order is part of the back-to-back agreement with the Python core);
#: ``-fvisibility=hidden``: only the FMI functions are exported, so several native FMUs
#: can share a process without their internal symbols meeting.
CFLAGS: tuple[str, ...] = (
    "-std=c99",
    "-pedantic",
    "-O2",
    "-shared",
    "-fPIC",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-ffp-contract=off",
    "-fvisibility=hidden",
)

#: Flags of the C host: an executable, same warnings and evaluation order.
_HOST_CFLAGS = ("-std=c99", "-pedantic", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off")

#: Added to :data:`CFLAGS` for the sanitised test builds (``sanitize=True``, clang): every
#: AddressSanitizer and UndefinedBehaviorSanitizer report aborts the process; the ASan
#: runtime is a shared library the host process preloads (see :func:`asan_runtime`). The
#: release build is not affected.
SANITIZER_FLAGS: tuple[str, ...] = (
    "-g",
    "-fno-omit-frame-pointer",
    "-fsanitize=address,undefined",
    "-fno-sanitize-recover=all",
    "-shared-libasan",
)

# -- platforms ---------------------------------------------------------------------------------


class ToolchainMissingError(RunError):
    """The compiler of a platform is not available here (the message says why and what
    to install)."""


@dataclass(frozen=True)
class Platform:
    """A target of the native binaries: where they go in the FMU and how they are compiled.

    Attributes
    ----------
    name : str
        The FMI 2.0 platform folder, also the name on the command line (``linux64``).
    fmi3_folder : str
        The FMI 3.0 platform tuple (``x86_64-linux``).
    compiler : str
        The C compiler, a program on ``PATH``.
    suffix : str
        Of the shared library (``.so``, ``.dll``).
    exe_suffix : str
        Of an executable (``""``, ``.exe``).
    cflags : tuple of str
        Flags of the FMU binaries (the shared library).
    libraries : tuple of str
        Linked after the sources.
    host_libraries : tuple of str
        Linked into the C host (:data:`HOST_SOURCE`).
    package : str
        The Debian package with the compiler, for the message when it is missing.
    build_os : str or None
        ``sys.platform`` on which ``compiler`` targets this platform (a native compiler);
        ``None`` for a cross compiler, usable from any build machine.
    """

    name: str
    fmi3_folder: str
    compiler: str
    suffix: str
    exe_suffix: str
    cflags: tuple[str, ...]
    libraries: tuple[str, ...]
    host_libraries: tuple[str, ...]
    package: str
    build_os: str | None

    def folder(self, fmi_version: int) -> str:
        """``binaries/<folder>`` of this platform for FMI ``fmi_version``."""
        return self.name if fmi_version == 2 else self.fmi3_folder

    def binary(self, identifier: str, fmi_version: int) -> str:
        """The binary's path inside the FMU, e.g. ``binaries/win64/MTNController.dll``."""
        return f"binaries/{self.folder(fmi_version)}/{identifier}{self.suffix}"

    def find_compiler(self, compiler: str | None = None) -> str:
        """The compiler's path.

        Raises
        ------
        ToolchainMissingError
            This build machine cannot target the platform, or the compiler is not on PATH.
        """
        if self.build_os is not None and not (
            sys.platform.startswith(self.build_os) and _machine() == "x86_64"
        ):
            raise ToolchainMissingError(
                f"{self.name}: '{self.compiler}' builds {self.name} binaries only on "
                f"{self.build_os} x86_64 (this is {sys.platform} {_machine()})"
            )
        path = shutil.which(compiler or self.compiler)
        if path is None:
            raise ToolchainMissingError(
                f"{self.name}: no C compiler: '{compiler or self.compiler}' is not on PATH "
                f"(Debian: apt-get install {self.package})"
            )
        return path


def _machine() -> str:
    machine = platform.machine().lower()
    return "x86_64" if machine in ("x86_64", "amd64") else machine


#: Other compiler settings of the linux64 binaries: ``{name: (compiler, flags removed,
#: flags added)}``. Not for release: they measure how far the results move between builds
#: (``benchmarks/spread.py``), which the tests' cross-implementation tolerances must exceed.
#: ``MTN_FMU_NATIVE_VARIANT=<name>`` in the environment builds :data:`LINUX64` so (read once,
#: when this module is imported), e.g. for a test run of the agreement tests.
BUILD_VARIANTS: dict[str, tuple[str, tuple[str, ...], tuple[str, ...]]] = {
    "release": ("cc", (), ()),
    # (at -O0 gcc 12 warns of a deliberate snprintf truncation that -O2 proves bounded)
    "O0": ("cc", ("-O2",), ("-O0", "-Wno-format-truncation")),
    "O3": ("cc", ("-O2",), ("-O3",)),
    "march-native": ("cc", (), ("-march=native",)),
    # fused multiply-adds wherever the compiler likes (x86-64-v3 has FMA)
    "fma-contract": ("cc", ("-ffp-contract=off",), ("-march=x86-64-v3", "-ffp-contract=fast")),
    "clang": ("clang", (), ()),
    "clang-O3-native-fma": (
        "clang",
        ("-O2", "-ffp-contract=off"),
        ("-O3", "-march=native", "-ffp-contract=fast"),
    ),
}

#: The environment variable that selects a :data:`BUILD_VARIANTS` entry.
BUILD_VARIANT_ENV = "MTN_FMU_NATIVE_VARIANT"


def _build_variant(base: Platform) -> Platform:
    """``base`` with the compiler settings of ``$MTN_FMU_NATIVE_VARIANT`` (default as is)."""
    name = os.environ.get(BUILD_VARIANT_ENV, "")
    if not name:
        return base
    if name not in BUILD_VARIANTS:
        raise InputError(
            f"{BUILD_VARIANT_ENV}={name!r} is not a build variant "
            f"(one of {', '.join(BUILD_VARIANTS)})"
        )
    compiler, removed, added = BUILD_VARIANTS[name]
    flags = tuple(f for f in base.cflags if f not in removed) + added
    return dataclasses.replace(base, compiler=compiler, cflags=flags)


#: Linux x86-64 with the system compiler and the flags above (or a build variant, see
#: :data:`BUILD_VARIANTS`).
LINUX64 = _build_variant(
    Platform(
        name="linux64",
        fmi3_folder="x86_64-linux",
        compiler="cc",
        suffix=".so",
        exe_suffix="",
        cflags=CFLAGS,
        libraries=("-lm",),
        host_libraries=("-ldl", "-lm"),
        package="gcc",
        build_os="linux",
    )
)

#: Windows x64, cross-compiled with MinGW-w64 against msvcrt.dll. The same flags but
#: ``-fPIC`` and ``-fvisibility`` (a DLL exports what is declared ``__declspec(dllexport)``,
#: which the FMI headers' ``FMI2_Export``/``FMI3_Export`` do on ``_WIN32``); libgcc linked
#: statically, so the DLL imports nothing but KERNEL32 and the C runtime; no time stamp in
#: the PE header and the default image base (ld derives its automatic one from the output
#: path, a temporary folder), so the same sources give the same DLL.
WIN64 = Platform(
    name="win64",
    fmi3_folder="x86_64-windows",
    compiler="x86_64-w64-mingw32-gcc",
    suffix=".dll",
    exe_suffix=".exe",
    cflags=(
        *(f for f in CFLAGS if f not in ("-fPIC", "-fvisibility=hidden")),
        "-static-libgcc",
        "-Wl,--no-insert-timestamp",
        "-Wl,--disable-auto-image-base",
    ),
    libraries=("-lm",),
    host_libraries=("-lm",),
    package="gcc-mingw-w64-x86-64",
    build_os=None,
)

#: Every platform, by name.
PLATFORMS: dict[str, Platform] = {p.name: p for p in (LINUX64, WIN64)}


def select_platforms(
    names: Sequence[str] | None = None,
) -> tuple[list[Platform], dict[str, str]]:
    """The platforms to build, and why the others are not built.

    Parameters
    ----------
    names : sequence of str, optional
        Platform names (``linux64``, ``win64``). Default: every platform of
        :data:`PLATFORMS` whose compiler is present.

    Returns
    -------
    platforms : list of Platform
        In the order of ``names`` (default: of :data:`PLATFORMS`).
    skipped : dict
        ``{name: reason}`` of the platforms left out by default (empty when named).

    Raises
    ------
    ValueError
        An unknown name.
    ToolchainMissingError
        A named platform's compiler is missing, or (by default) every platform's.
    """
    if names is not None:
        _check_platform_names(names)
        chosen = [PLATFORMS[n] for n in dict.fromkeys(names)]
        for target in chosen:
            target.find_compiler()
        return chosen, {}
    chosen, skipped = [], {}
    for target in PLATFORMS.values():
        try:
            target.find_compiler()
        except ToolchainMissingError as exc:
            skipped[target.name] = str(exc)
        else:
            chosen.append(target)
    if not chosen:
        raise ToolchainMissingError("no platform can be built: " + "; ".join(skipped.values()))
    return chosen, skipped


def _check_platform_names(names: Sequence[str]) -> None:
    unknown = [n for n in names if n not in PLATFORMS]
    if unknown or not names:
        raise InputError(
            f"unknown platform {', '.join(map(repr, unknown))}" if unknown else "no platform"
        )


def parse_platforms(text: str) -> list[str]:
    """``"linux64,win64"`` -> ``["linux64", "win64"]`` (the ``--platforms`` option)."""
    names = [part.strip() for part in text.split(",") if part.strip()]
    try:
        _check_platform_names(names)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{exc} (choose from {', '.join(PLATFORMS)})") from None
    return names


def platform_report(platforms: Sequence[Platform], skipped: Mapping[str, str]) -> list[str]:
    """The lines that say which platforms are built and why the others are not."""
    lines = ["native binaries for " + ", ".join(p.name for p in platforms)]
    lines += [f"no {name} binaries: {reason}" for name, reason in skipped.items()]
    return lines


def add_platforms_option(parser: argparse.ArgumentParser) -> None:
    """``--platforms linux64,win64`` (shared by ``mtn-fmu build``)."""
    parser.add_argument(
        "--platforms",
        type=parse_platforms,
        default=None,
        help=f"binaries to build, comma-separated ({', '.join(PLATFORMS)}; default: every "
        "platform whose compiler is present)",
    )


# -- compiling ---------------------------------------------------------------------------------


def fmi_headers() -> Path:
    """FMPy's folder with the FMI 2.0 and 3.0 headers."""
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (headers / "fmi2Functions.h").is_file() or not (headers / "fmi3Functions.h").is_file():
        raise RunError(f"FMI headers not found in {headers}")
    return headers


def compile_library(
    sources: Sequence[Path],
    include_dirs: Sequence[Path],
    output: Path,
    compiler: str | None = None,
    extra_flags: Sequence[str] = (),
    target: Platform = LINUX64,
    shared: bool = True,
) -> Path:
    """Compile C99 sources into a shared library with the platform's flags and libraries.

    Parameters
    ----------
    sources : sequence of Path
        The ``.c`` files.
    include_dirs : sequence of Path
        ``-I`` folders.
    output : Path
        The library to write.
    compiler : str, optional
        The C compiler; default the platform's (``cc`` on ``PATH`` for :data:`LINUX64`).
    extra_flags : sequence of str
        Appended to the platform's flags (:data:`CFLAGS` for :data:`LINUX64`).
    target : Platform
        What to build for.
    shared : bool
        A shared library; ``False``: an executable (the flags less ``-shared`` and
        ``-fPIC``, e.g. a fuzzer).

    Returns
    -------
    Path
        ``output``.

    Raises
    ------
    ToolchainMissingError
        No compiler for the platform.
    RuntimeError
        The compilation failed (the message has the command and stderr).
    """
    flags = target.cflags if shared else [f for f in target.cflags if f not in ("-shared", "-fPIC")]
    command = [target.find_compiler(compiler), *flags, *extra_flags]
    for folder in include_dirs:
        command += ["-I", str(folder)]
    command += ["-o", str(output), *(str(s) for s in sources), *target.libraries]
    _run_compiler(command, output)
    return output


def compile_host(
    output_dir: Path,
    target: Platform = LINUX64,
    extra_flags: Sequence[str] = (),
    compiler: str | None = None,
) -> Path:
    """Compile the C co-simulation master :data:`HOST_SOURCE` for a platform.

    Parameters
    ----------
    output_dir : Path
        Where to write ``fmu_host`` (``fmu_host.exe`` for Windows).
    target : Platform
        The platform it runs on (``WIN64``: under Wine here, loading the ``win64`` DLLs).
    extra_flags : sequence of str
        Added to the flags (``-g`` for valgrind's messages, the sanitizers').
    compiler : str, optional
        Instead of the platform's compiler (clang for a sanitised host).

    Returns
    -------
    Path
        The executable.
    """
    exe = Path(output_dir) / f"fmu_host{target.exe_suffix}"
    command = [target.find_compiler(compiler), *_HOST_CFLAGS, *extra_flags]
    command += ["-I", str(fmi_headers())]
    command += ["-o", str(exe), str(HOST_SOURCE), *target.host_libraries]
    _run_compiler(command, exe)
    return exe


def compile_loop_library(
    output: Path, target: Platform = LINUX64, compiler: str | None = None
) -> Path:
    """Compile the loop library :data:`LOOP_SOURCE` with the flags of the FMU binaries.

    Parameters
    ----------
    output : Path
        The shared library to write (``.so``, ``.dll``).
    target : Platform
        The platform the library is loaded on.
    compiler : str, optional
        Instead of the platform's compiler.

    Returns
    -------
    Path
        ``output``.

    Raises
    ------
    ToolchainMissingError, RuntimeError
        As :func:`compile_library`.
    """
    return compile_library([LOOP_SOURCE], [fmi_headers()], Path(output), compiler, (), target)


def _run_compiler(command: Sequence[str], output: Path) -> None:
    result = subprocess.run(list(command), capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise RunError(
            f"compiling {output.name} failed (exit code {result.returncode}):\n"
            f"$ {' '.join(command)}\n{result.stderr}"
        )


def sanitizer_compiler() -> str:
    """The clang the sanitised and fuzzing builds need (Debian: ``clang``,
    ``libclang-rt-14-dev``).

    Raises
    ------
    RuntimeError
        clang is not on ``PATH``.
    """
    clang = shutil.which("clang")
    if clang is None:
        raise RunError(
            "the sanitised and fuzzing builds need clang: apt-get install clang libclang-rt-14-dev"
        )
    return clang


def asan_runtime(compiler: str | None = None) -> Path:
    """The shared AddressSanitizer runtime of ``compiler`` (default clang), which a host
    process must preload (``LD_PRELOAD``) to load a sanitised FMU.

    Raises
    ------
    RuntimeError
        No clang, or its ASan runtime is not installed.
    """
    cc = compiler or sanitizer_compiler()
    result = subprocess.run(
        [cc, "-print-file-name=libclang_rt.asan-x86_64.so"],
        capture_output=True,
        text=True,
        check=False,
    )
    path = Path(result.stdout.strip())
    if result.returncode != 0 or not path.is_absolute() or not path.is_file():
        raise RunError(
            f"{cc} has no shared ASan runtime (libclang_rt.asan-x86_64.so): "
            "apt-get install libclang-rt-14-dev"
        )
    return path
