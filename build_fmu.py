"""Build an FMI 2.0 co-simulation FMU of a scene with pythonfmu.

    python build_fmu.py [SCENE.toml] [-o OUT.fmu]

Defaults: scenes/two_link.toml, build/<scene name>.fmu. The FMU carries the scene
(resources/flexbeam_scene.toml), the ``model`` package with the kernels the scene's
first step uses compiled (numba's cache: the first run on a machine of the same CPU
loads them instead of compiling, see model/compiled.py) and the
slave (fmu_src/flexbeam_slave.py, flexbeam_fmu.py); modelIdentifier and modelName are the scene
name. It supports fmi2Get/SetFMUstate and state serialization. The linux64 binary
is a status shim (fmu_src/status_shim.c, compiled here with the C compiler $CC,
default cc) in front of pythonfmu's library, so that the FMU can return
fmi2Error; without a compiler the build warns and keeps pythonfmu's binary, whose
failures can only be fmi2Discard or fmi2Fatal. The build checks the result with
fmpy.validation.validate_fmu and fails (exit 1, no FMU left behind) if it reports
anything. A Python with numpy, scipy, numba and pythonfmu
is still needed where the FMU runs: pythonfmu FMUs run in the host's interpreter.
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent
SLAVE = ROOT / "fmu_src" / "flexbeam_slave.py"    # pythonfmu's entry script
SLAVE_IMPL = ROOT / "fmu_src" / "flexbeam_fmu.py"  # the slave class it imports
SHIM = ROOT / "fmu_src" / "status_shim.c"
PYTHONFMU_LIBRARY = "libpythonfmu-export.so"  # the name the shim loads it by
MODEL = ROOT / "model"
DEFAULT_SCENE = ROOT / "scenes" / "two_link.toml"
SCENE_FILE = "flexbeam_scene.toml"  # the name the slave reads (flexbeam_slave.SCENE_FILE)


class BuildError(RuntimeError):
    pass


def build_fmu(scene_path=DEFAULT_SCENE, out=None, validate=True):
    """Build the FMU of ``scene_path``; returns its path."""
    sys.path.insert(0, str(ROOT))  # this checkout's `model`, also for the slave at build time
    import model
    from pythonfmu.builder import FmuBuilder

    scene = model.load_scene(scene_path)  # SceneError: the message says what to fix
    out = Path(out) if out else ROOT / "build" / f"{scene.name}.fmu"
    if out.suffix != ".fmu":
        raise BuildError(f"{out}: the output file must end in .fmu")
    out.parent.mkdir(parents=True, exist_ok=True)
    package = compiled_package(scene_path)
    with tempfile.TemporaryDirectory(prefix="flexbeam_build_") as tmp:
        staging = Path(tmp)
        shutil.copy2(scene_path, staging / SCENE_FILE)
        built = FmuBuilder.build_FMU(SLAVE, dest=out,
                                     project_files=[package, staging / SCENE_FILE, SLAVE_IMPL],
                                     canGetAndSetFMUstate=True, canSerializeFMUstate=True)
    built = Path(built)
    add_compiled_cache(built, package)
    install_status_shim(built, scene.name)
    if validate:
        problems = validate_fmu(built)
        if problems:
            built.unlink()
            raise BuildError(f"{built} failed validation (removed):\n  " + "\n  ".join(problems))
    return built


PRECOMPILE = """
import sys
sys.path.insert(0, sys.argv[1])
import model
sim = model.Simulation(model.assemble(model.load_scene(sys.argv[2])))
sim.advance(sim.time + sim.model.scene.experiment.step)
"""


def compiled_package(scene_path):
    """A copy of ``model`` under build/, named after the sources' digest, their times
    pinned (model.compiled), with the kernels the scene's first step uses compiled into
    its cache (kept for the next build from the same sources)."""
    from model.compiled import pin_source_times, source_digest
    root = ROOT / "build" / "fmu_model" / source_digest(MODEL)[:16]
    package = root / "model"
    if not (package / "__init__.py").is_file():
        root.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".copy-", dir=root.parent))
        shutil.copytree(MODEL, tmp / "model",
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc"))
        pin_source_times(tmp / "model")
        try:
            os.rename(tmp, root)
        except OSError:  # another build made it first
            shutil.rmtree(tmp, ignore_errors=True)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}  # the in-tree cache
    run = subprocess.run([sys.executable, "-c", PRECOMPILE, str(root),
                          str(Path(scene_path).resolve())], env=env, capture_output=True, text=True)
    if run.returncode != 0:
        print(f"build_fmu: warning: the scene's first step failed, so the FMU carries no "
              f"compiled kernels (its first run compiles them):\n{run.stderr[-2000:]}",
              file=sys.stderr)
    return package


def add_compiled_cache(fmu, package):
    """Add the package's compiled cache to the FMU's copy of it (pythonfmu leaves out
    __pycache__ folders)."""
    from model.compiled import cache_files
    with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as dst:
        for path in cache_files(package):
            dst.write(path, (Path("resources") / "model" / path.relative_to(package)).as_posix())


def install_status_shim(fmu, identifier):
    """Make the linux64 binary the status shim, pythonfmu's library beside it."""
    import fmpy
    binary = f"binaries/linux64/{identifier}.so"
    with tempfile.TemporaryDirectory(prefix="flexbeam_shim_") as tmp:
        shim = Path(tmp) / "shim.so"
        command = [os.environ.get("CC", "cc"), "-shared", "-fPIC", "-O2",
                   f"-I{Path(fmpy.__file__).parent / 'c-code'}", "-o", str(shim), str(SHIM),
                   "-ldl"]
        try:
            subprocess.run(command, check=True, capture_output=True, text=True)
        except (OSError, subprocess.CalledProcessError) as exc:
            detail = getattr(exc, "stderr", "") or exc
            print(f"build_fmu: warning: cannot compile the status shim ({detail}); the FMU "
                  f"keeps pythonfmu's binary and reports failures as fmi2Discard or fmi2Fatal",
                  file=sys.stderr)
            return
        rebuilt = Path(tmp) / "fmu.zip"
        with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(rebuilt, "w", zipfile.ZIP_DEFLATED) as dst:
            for item in src.infolist():
                data = src.read(item)
                if item.filename == binary:
                    dst.writestr(f"binaries/linux64/{PYTHONFMU_LIBRARY}", data)
                    dst.write(shim, binary)
                else:
                    dst.writestr(item, data)
        shutil.move(rebuilt, fmu)


def validate_fmu(path):
    """fmpy.validation.validate_fmu's messages (empty: valid)."""
    from fmpy.validation import validate_fmu as fmpy_validate
    return [str(p) for p in fmpy_validate(str(path))]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", nargs="?", default=str(DEFAULT_SCENE), help="scene file (TOML)")
    parser.add_argument("-o", "--output", help="FMU file (default build/<scene name>.fmu)")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    import model
    try:
        path = build_fmu(args.scene, args.output)
    except (model.SceneError, BuildError) as exc:
        print(f"build_fmu: {exc}", file=sys.stderr)
        return 1
    print(f"built {path} (validate_fmu: no problems)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
