"""FMI 2.0 callbacks for tests that drive an FMU through FMPy's low-level classes."""

from __future__ import annotations

from fmpy import calloc, free
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

LogRecord = tuple[int, str, str]  # (status, category, message)


def recording_callbacks(records: list[LogRecord]) -> fmi2CallbackFunctions:
    """FMI callbacks whose logger appends ``(status, category, message)`` to ``records``."""

    def logger(env: object, instance: bytes, status: int, category: bytes, message: bytes) -> None:
        records.append((status, category.decode(), message.decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    return callbacks
