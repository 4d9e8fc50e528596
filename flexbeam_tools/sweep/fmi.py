"""FMPy's co-simulation slaves of FMI 2.0 and 3.0 FMUs, instantiated with a logger.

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


def fmi3_log_message(logger, instance):
    """The ``logMessage`` function of ``FMU3Slave.instantiate``: calls ``logger(instance,
    status, category, message)`` as :func:`fmi2_callbacks` does (FMI 3.0 passes no
    instance name: it is ``instance``). FMPy keeps the callback on the slave."""
    def log(env, status, category, message):
        logger(instance, int(status), _text(category), _text(message))
    return log


def cs_slave(model_description, unzipdir, instance_name):
    """FMPy's co-simulation slave (FMU2Slave or FMU3Slave, not instantiated) of an extracted
    FMI 2.0 or 3.0 FMU; ValueError for any other FMU."""
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    md = model_description
    cls = {"2.0": FMU2Slave, "3.0": FMU3Slave}.get(md.fmiVersion)
    if cls is None or md.coSimulation is None:
        raise ValueError(f"{md.modelName}: not an FMI 2.0 or 3.0 co-simulation FMU (FMI "
                         f"{md.fmiVersion}{', no co-simulation' if md.coSimulation is None else ''})")
    return cls(guid=md.guid, unzipDirectory=unzipdir,
               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)


def instantiate(slave, logger):
    """Instantiate FMPy's ``slave`` (FMU2Slave or FMU3Slave) with logging on, the FMU's
    messages to ``logger(instance, status, category, message)``."""
    from fmpy.fmi3 import FMU3Slave
    if isinstance(slave, FMU3Slave):
        slave.instantiate(loggingOn=True, logMessage=fmi3_log_message(logger, slave.instanceName))
    else:
        slave.instantiate(callbacks=fmi2_callbacks(logger), loggingOn=True)
