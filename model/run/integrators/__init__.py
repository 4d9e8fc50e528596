"""Integrators by name (``solver.method``); the contract a method follows is in
:mod:`model.run.integrators.base`.

Importing this package imports no method, nor numba: ``METHODS`` knows the names,
and a method's module (with its compiled loop) is imported when the method is
first looked up, so a scene loads and validates without the compiler and a
simulation compiles only its own method.
"""
import importlib
from collections.abc import Mapping

from ...scene import schema

#: method name -> (module of this package, class)
_MODULES = {"rk4": ("rk4", "RK4"), "verlet": ("verlet", "Verlet"),
            "dopri5": ("dopri5", "Dopri5"), "genalpha": ("genalpha", "GenAlpha")}
#: names this package exports lazily -> the module that defines them
_LAZY = {"Integrator": "base", "OK": "base", "NOT_FINITE": "base", "STEP_UNDERFLOW": "base",
         "WORK_LIMIT": "base",
         "NEWTON_FAILED": "genalpha",
         **{cls: module for module, cls in _MODULES.values()}}


class _Methods(Mapping):
    """The registry: iterating gives the names, looking one up imports its class."""

    def __getitem__(self, name):
        module, cls = _MODULES[name]
        return getattr(importlib.import_module(f".{module}", __name__), cls)

    def __contains__(self, name):
        return name in _MODULES  # without importing the method

    def __iter__(self):
        return iter(_MODULES)

    def __len__(self):
        return len(_MODULES)

    def __repr__(self):
        return f"METHODS({', '.join(_MODULES)})"


METHODS = _Methods()
assert list(_MODULES) == list(schema.METHODS), "the scene schema lists other solver.method names"


def make_integrator(method, dt, **options):
    """An integrator by name; ``options`` are solver settings (rtol, atol, rho_inf, ...),
    of which each method takes the ones it uses."""
    if method not in METHODS:
        raise ValueError(f"solver.method = {method!r} is not one of "
                         f"{', '.join(METHODS)}")
    cls = METHODS[method]
    return cls(dt, **{name: options[name] for name in cls.options})


def __getattr__(name):
    try:
        module = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    return getattr(importlib.import_module(f".{module}", __name__), name)


__all__ = ["METHODS", "make_integrator", *_LAZY]
