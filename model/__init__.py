"""Planar networks of flexible beams with large rotations (Lee's method).

Data flows one way: load_scene(path) -> Scene -> assemble(scene) -> Model ->
Simulation(model) -> outputs. The package is in wings, each importing only from the
wings before it in this list (tests/test_layers.py checks it)::

    scene/     the scene files: schema, reader, parameters, limits, input signals
    physics/   the compiled forces, tangent and outputs, and the state's layout
    assembly/  assemble(scene) -> Model: topology, loops, stencils, the kernels' arrays
    run/       Simulation: step, advance, simulate; the integrators; the state format
    analysis/  linearize, Model Exchange, the names of the states

This module is the package's one door: what callers outside it (the command line, the
FMU slave, sweeps, users) need is exported here, and each wing's docstring describes its
files. The names are imported on first use, so that ``import model`` is cheap and
loading a scene imports neither numba nor the integrators; the compiled kernels load
with the first module that needs them.
"""
import importlib

#: exported name -> (module of this package that defines it, its attribute; None: the
#: module itself)
_EXPORTS = {
    "Scene": ("scene.reader", "Scene"), "load_scene": ("scene.reader", "load_scene"),
    "scene_from_dict": ("scene.reader", "scene_from_dict"),
    "SceneError": ("scene.errors", "SceneError"),
    "InputSignals": ("scene.inputs", "InputSignals"),
    "model_parameters": ("scene.parameters", "model_parameters"),
    "Model": ("assembly.network", "Model"), "assemble": ("assembly.network", "assemble"),
    "Simulation": ("run.simulation", "Simulation"), "Outcome": ("run.simulation", "Outcome"),
    "simulate": ("run.simulation", "simulate"),
    "DivergenceError": ("run.simulation", "DivergenceError"),
    "WorkLimitError": ("run.simulation", "WorkLimitError"),
    "StateFormatError": ("run.state_format", "StateFormatError"),
    "state_format": ("run.state_format", None), "stability": ("run.stability", None),
    "linearize": ("analysis.linear", "linearize"),
    "LinearModel": ("analysis.linear", "LinearModel"),
    "LinearizeError": ("analysis.linear", "LinearizeError"),
    "jacobians": ("analysis.linear", "jacobians"),
    "ExchangeView": ("analysis.exchange", "ExchangeView"),
    "gap_names": ("analysis.exchange", "gap_names"),
    "state_names": ("analysis.states", "state_names"),
}

__all__ = list(_EXPORTS)  # and __version__, the project's version (pyproject.toml)


def _version():
    """The project's version: the checkout's pyproject.toml where this package runs from
    one (a source checkout, an editable install), else the installed package's metadata."""
    from pathlib import Path
    pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
    if pyproject.is_file():
        import tomllib
        with open(pyproject, "rb") as f:
            project = tomllib.load(f).get("project", {})
        if project.get("name") == "flexbeam-fmu":
            return project["version"]
    import importlib.metadata
    try:
        return importlib.metadata.version("flexbeam-fmu")
    except importlib.metadata.PackageNotFoundError:  # a copy of the sources alone
        return "0+unknown"


def __getattr__(name):
    if name == "__version__":
        globals()[name] = _version()
        return globals()[name]
    try:
        module, attribute = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = importlib.import_module(f".{module}", __name__)
    if attribute is not None:
        value = getattr(value, attribute)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
