"""Build an FMI 2.0 co-simulation FMU of a scene with pythonfmu.

    python build_fmu.py [SCENE.toml] [-o OUT.fmu]

Defaults: scenes/two_link.toml, build/<scene name>.fmu. The FMU carries the scene
(resources/flexbeam_scene.toml), the ``model`` package (sources only), the slave
package (fmu_src/flexbeam_fmu) with pythonfmu's entry script (fmu_src/flexbeam_slave.py),
and resources/flexbeam_runtime.cfg; modelIdentifier and modelName are the scene name.
It supports fmi2Get/SetFMUstate and state serialization.

The linux64 binary is the project's runtime (fmu_src/runtime/*.c, compiled here with
the C compiler $CC, default cc, against this Python's headers; it links no libpython).
flexbeam_runtime.cfg records the slave package's unique name and this interpreter
(its libpython, home and site-packages), which a host that runs no Python starts;
$FLEXBEAM_PYTHON at run time names another. The FMU also carries the numba cache
the build compiled (resources/flexbeam_numba_cache.zip), which a user's empty cache
starts from. Without a compiler or Python headers the
build warns and keeps pythonfmu's binary (fmi2Discard or fmi2Fatal for every failure;
a native host then needs LD_PRELOAD and PYTHONHOME). The win64 binary is pythonfmu's.
The build checks the result with fmpy.validation.validate_fmu and fails (exit 1, no
FMU left behind) if it reports anything.
"""
import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent
SLAVE = ROOT / "fmu_src" / "flexbeam_slave.py"  # pythonfmu's entry script
SLAVE_PACKAGE = ROOT / "fmu_src" / "flexbeam_fmu"  # the slave class and its helpers
RUNTIME_SOURCES = sorted((ROOT / "fmu_src" / "runtime").glob("*.c"))
MODEL = ROOT / "model"
DEFAULT_SCENE = ROOT / "scenes" / "two_link.toml"
SCENE_FILE = "flexbeam_scene.toml"  # the name the slave reads (flexbeam_fmu.slave.SCENE_FILE)
RUNTIME_CONFIG = "flexbeam_runtime.cfg"  # read by fmu_src/runtime (embed.c, fmi2.c)
SOURCES_ONLY = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc")


class BuildError(RuntimeError):
    pass


def build_fmu(scene_path=DEFAULT_SCENE, out=None, validate=True, model_package=MODEL):
    """Build the FMU of ``scene_path`` (with the ``model`` sources of ``model_package``,
    default this checkout's); returns its path."""
    sys.path.insert(0, str(ROOT))  # this checkout's `model`
    import model
    from pythonfmu.builder import FmuBuilder

    scene = model.load_scene(scene_path)  # SceneError: the message says what to fix
    out = Path(out) if out else ROOT / "build" / f"{scene.name}.fmu"
    if out.suffix != ".fmu":
        raise BuildError(f"{out}: the output file must end in .fmu")
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="flexbeam_build_") as tmp:
        staging = Path(tmp)
        shutil.copytree(model_package, staging / "model", ignore=SOURCES_ONLY)
        shutil.copytree(SLAVE_PACKAGE, staging / SLAVE_PACKAGE.name, ignore=SOURCES_ONLY)
        shutil.copy2(scene_path, staging / SCENE_FILE)
        (staging / RUNTIME_CONFIG).write_text("\n".join(runtime_config(staging)) + "\n")
        built = FmuBuilder.build_FMU(SLAVE, dest=out,
                                     project_files=[staging / "model", staging / SCENE_FILE,
                                                    staging / SLAVE_PACKAGE.name,
                                                    staging / RUNTIME_CONFIG],
                                     canGetAndSetFMUstate=True, canSerializeFMUstate=True)
    built = Path(built)
    install_runtime(built, scene.name)
    add_compiled_cache(built)
    if validate:
        problems = validate_fmu(built)
        if problems:
            built.unlink()
            raise BuildError(f"{built} failed validation (removed):\n  " + "\n  ".join(problems))
    return built


def package_name(folder):
    """The slave package's import name in the FMU: unique to its sources, so that two
    FMUs built from different sources can run in one process."""
    h = hashlib.sha256()
    for path in sorted(Path(folder).rglob("*.py")):
        h.update(path.relative_to(folder).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return f"flexbeam_fmu_{h.hexdigest()[:12]}"


def runtime_config(staging):
    """The lines of flexbeam_runtime.cfg: the slave, and the interpreter that builds."""
    sys.path.insert(0, str(SLAVE_PACKAGE))
    try:
        from interpreter import record_lines
    finally:
        sys.path.remove(str(SLAVE_PACKAGE))
    lines = [f"slave.package={package_name(staging / SLAVE_PACKAGE.name)}"]
    try:
        lines += record_lines()
    except SystemExit as exc:  # no shared libpython: Python hosts only
        print(f"build_fmu: warning: {exc}", file=sys.stderr)
    return lines


def compile_runtime(target):
    """Compile fmu_src/runtime into ``target``; the compiler's message on failure."""
    import fmpy
    command = [os.environ.get("CC", "cc"), "-shared", "-fPIC", "-O2", "-fvisibility=hidden",
               f"-I{sysconfig.get_paths()['include']}",
               f"-I{Path(fmpy.__file__).parent / 'c-code'}", "-o", str(target),
               *map(str, RUNTIME_SOURCES), "-ldl", "-lpthread",
               "-Wl,-z,defs"]  # every Py* function is resolved at run time, none linked
    try:
        subprocess.run(command, check=True, capture_output=True, text=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        return getattr(exc, "stderr", "") or str(exc)
    return None


def install_runtime(fmu, identifier):
    """Make the linux64 binary the project's runtime (pythonfmu's stays for win64)."""
    binary = f"binaries/linux64/{identifier}.so"
    with tempfile.TemporaryDirectory(prefix="flexbeam_runtime_") as tmp:
        runtime = Path(tmp) / "runtime.so"
        problem = compile_runtime(runtime)
        if problem:
            print(f"build_fmu: warning: cannot compile the FMU runtime ({problem.strip()}); "
                  f"the FMU keeps pythonfmu's binary, which reports failures as fmi2Discard or "
                  f"fmi2Fatal", file=sys.stderr)
            return
        rebuilt = Path(tmp) / "fmu.zip"
        with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(rebuilt, "w", zipfile.ZIP_DEFLATED) as dst:
            for item in src.infolist():
                if item.filename == binary:
                    dst.write(runtime, binary)
                else:
                    dst.writestr(item, src.read(item))
        shutil.move(rebuilt, fmu)


def add_compiled_cache(fmu):
    """Ship the numba cache the build compiled (pythonfmu's builder instantiates the slave,
    which compiles the kernels in the cached copy of these sources): a user's first run
    then starts from it (fmu_src/flexbeam_fmu/loader.py)."""
    sys.path.insert(0, str(SLAVE_PACKAGE))
    try:
        import loader
    finally:
        sys.path.remove(str(SLAVE_PACKAGE))
    with zipfile.ZipFile(fmu) as z:
        sources = {n[len("resources/model/"):]: z.read(n) for n in z.namelist()
                   if n.startswith("resources/model/") and n.endswith(".py")}
    with tempfile.TemporaryDirectory(prefix="flexbeam_seed_") as tmp:
        for name, data in sources.items():
            (Path(tmp) / name).parent.mkdir(parents=True, exist_ok=True)
            (Path(tmp) / name).write_bytes(data)
        copy = loader.cache_root() / f"model-{loader.source_digest(tmp)}" / "model"
    files = loader.compiled_cache(copy) if copy.is_dir() else []
    if not files:
        return
    with tempfile.TemporaryDirectory(prefix="flexbeam_seed_") as tmp:
        seed = Path(tmp) / loader.SEED
        with zipfile.ZipFile(seed, "w", zipfile.ZIP_DEFLATED) as z:
            for folder, path in files:
                z.write(path, (folder / path.name).as_posix())
        with zipfile.ZipFile(fmu, "a", zipfile.ZIP_STORED) as z:  # compressed already
            z.write(seed, f"resources/{loader.SEED}")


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
