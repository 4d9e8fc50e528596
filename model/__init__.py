"""Planar networks of flexible beams with large rotations (Lee's method).

Data flows one way::

    load_scene(path) -> Scene -> assemble(scene) -> Model -> Simulation -> outputs

The names below are imported on first use, so that ``import model`` is cheap and
loading a scene imports neither numba nor the integrators; the compiled kernels
load with the first module that needs them (:mod:`model.assembly` on).
"""
import importlib

#: exported name -> the module of this package that defines it (None: the module itself)
_EXPORTS = {"Model": "assembly", "assemble": "assembly", "InputSignals": "inputs",
            "Scene": "scene", "SceneError": "scene", "load_scene": "scene",
            "scene_from_dict": "scene", "DivergenceError": "simulation",
            "Simulation": "simulation", "WorkLimitError": "simulation",
            "simulate": "simulation", "linearize": "linear", "LinearModel": "linear",
            "LinearizeError": "linear", "stability": None, "state_format": None}

__all__ = [name for name, module in _EXPORTS.items() if module is not None]


def __getattr__(name):
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = importlib.import_module(f".{module or name}", __name__)
    if module is not None:
        value = getattr(value, name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
