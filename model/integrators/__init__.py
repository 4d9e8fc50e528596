"""Integrators by name (``solver.method``)."""
from .. import schema
from .base import NOT_FINITE, OK, STEP_UNDERFLOW, Integrator
from .dopri5 import Dopri5
from .genalpha import NEWTON_FAILED, GenAlpha
from .rk4 import RK4
from .verlet import Verlet

METHODS = {cls.name: cls for cls in (RK4, Verlet, Dopri5, GenAlpha)}
assert list(METHODS) == list(schema.METHODS), "the scene schema lists other solver.method names"


def make_integrator(method, dt, **options):
    """An integrator by name; ``options`` are solver settings (rtol, atol, rho_inf, ...),
    of which each method takes the ones it uses."""
    try:
        cls = METHODS[method]
    except KeyError:
        raise ValueError(f"solver.method = {method!r} is not one of "
                         f"{', '.join(METHODS)}") from None
    return cls(dt, **{name: options[name] for name in cls.options})
