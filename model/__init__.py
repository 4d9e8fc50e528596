"""Planar networks of flexible beams with large rotations (Lee's method, METHOD.md).

Data flows one way::

    load_scene(path) -> Scene -> assemble(scene) -> Model -> Simulation -> outputs
"""
from .compiled import drop_stale_cache

drop_stale_cache()  # before any kernel module is imported and loads its cache

# the imports below load the compiled kernels
from .assembly import Model, assemble
from .inputs import InputSignals
from .scene import Scene, SceneError, load_scene, scene_from_dict
from . import stability, state_format
from .simulation import DivergenceError, Simulation, WorkLimitError, simulate

__all__ = ["Model", "assemble", "InputSignals", "Scene", "SceneError", "load_scene",
           "scene_from_dict", "DivergenceError", "Simulation", "WorkLimitError", "simulate"]
