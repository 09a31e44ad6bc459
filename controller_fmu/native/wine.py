"""Run Windows programs under Wine in a throwaway prefix: the Windows check of the tests.

The ``win64`` binaries of the native FMUs are cross-compiled with MinGW-w64; Wine (Debian's
``wine`` with ``wine64``) runs them here. :func:`wine_session` makes a temporary
``WINEPREFIX`` that lives as long as the ``with`` block, with an environment that keeps the
first start (the ``wineboot`` that creates the prefix, ~5 s) quiet and as short as it gets:

* ``WINEDEBUG=-all``: no debug channels on stderr;
* ``WINEDLLOVERRIDES=mscoree,mshtml=;winemenubuilder.exe=d``: no Mono or Gecko installer
  (they would ask to download), no desktop menu entries;
* no ``DISPLAY``: console programs need no X server, and nothing tries to open a window.

At the end the prefix's ``wineserver`` (started by this session) is stopped with
``wineserver -k`` and the prefix is removed.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from mtn_fmu.errors import RunError

__all__ = ["WINE_PACKAGES", "WineSession", "WineUnavailableError", "find_wine", "wine_session"]

#: The Debian packages that provide ``wine`` for 64-bit programs.
WINE_PACKAGES = ("wine", "wine64")


class WineUnavailableError(RunError):
    """``wine`` or ``wineserver`` is not on PATH."""


def find_wine() -> tuple[str, str]:
    """``(wine, wineserver)`` paths.

    Raises
    ------
    WineUnavailableError
        Either is missing; the message names the Debian packages.
    """
    wine, server = shutil.which("wine"), shutil.which("wineserver")
    if wine is None or server is None:
        raise WineUnavailableError(
            "wine is not installed (Debian: apt-get install " + " ".join(WINE_PACKAGES) + ")"
        )
    return wine, server


@dataclass(frozen=True)
class WineSession:
    """A Wine prefix and the environment that selects it."""

    prefix: Path
    env: dict[str, str]
    wine: str

    def run(
        self, command: Sequence[str | os.PathLike[str]], timeout: float = 120.0
    ) -> subprocess.CompletedProcess[str]:
        """Run a Windows program (``command[0]``, an ``.exe`` path) and capture its output.

        Raises
        ------
        subprocess.TimeoutExpired
            It ran longer than ``timeout`` seconds.
        """
        return subprocess.run(
            [self.wine, *(str(part) for part in command)],
            env=self.env,
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )


@contextmanager
def wine_session() -> Iterator[WineSession]:
    """A temporary Wine prefix (see the module's docstring); removed on exit.

    Raises
    ------
    WineUnavailableError
        Wine is not installed.
    """
    wine, server = find_wine()
    prefix = Path(tempfile.mkdtemp(prefix="mtn_wine_"))
    env = {key: value for key, value in os.environ.items() if key != "DISPLAY"}
    env.update(
        WINEPREFIX=str(prefix),
        WINEARCH="win64",
        WINEDEBUG="-all",
        WINEDLLOVERRIDES="mscoree,mshtml=;winemenubuilder.exe=d",
    )
    try:
        yield WineSession(prefix, env, wine)
    finally:
        # the wineserver of this prefix only (it lingers a few seconds after the last program)
        subprocess.run([server, "-k"], env=env, capture_output=True, timeout=60, check=False)
        shutil.rmtree(prefix, ignore_errors=True)
