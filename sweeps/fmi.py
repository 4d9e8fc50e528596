"""The FMI 2.0 callback functions an FMPy ``FMU2Slave`` is instantiated with.

One helper for every master in this project that wants the FMU's log messages (the
sweep runner, the tests' slaves). A plain pythonfmu FMU (such as the PD controller of
examples/) reports nothing, not even an exception at instantiation, unless logging is
on and a logger is given; this project's runtime passes errors to the logger always.
"""
from __future__ import annotations

from ctypes import byref


def fmi2_callbacks(logger):
    """``fmi2CallbackFunctions`` for ``FMU2Slave.instantiate(callbacks=...)``: FMPy's
    calloc and free for memory, and a logger that calls ``logger(instance, status,
    category, message)`` with the instance name, category and message decoded to str
    and the status an int (0 ok ... 4 fatal).

    FMPy's native proxy formats the printf-style message (ctypes cannot pass the
    variadic arguments) and holds a single Python logger for the whole process: the
    one of the callbacks made last receives the messages of every instance. A
    master that runs instances with different loggers side by side routes by
    instance name in one logger. Keep the returned structure alive as long as an
    instance uses it (``FMU2Slave.instantiate`` keeps it on the slave)."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    def log(env, instance, status, category, message):
        logger(_text(instance), int(status), _text(category), _text(message))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(log)  # the structure keeps it alive
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))
    return callbacks


def _text(raw):
    return raw.decode("utf-8", "replace") if raw else ""
