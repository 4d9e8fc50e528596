"""Build an FMI 2.0 or 3.0 FMU of a scene: co-simulation and Model Exchange in one.

    flexbeam-build [SCENE.toml] [-o OUT.fmu] [--set NAME=VALUE ...] [--interfaces cs]
                   [--fmi-version 3] [--methods rk4,verlet|all]
                                                    (python build_fmu.py ... in a checkout)

Defaults: the checkout's scenes/two_link.toml, FMI 2.0, build/<model identifier>.fmu
(FMI 3.0: build/<model identifier>-fmi3.fmu) in the working folder. The FMU carries the scene (resources/flexbeam_scene.toml), the ``model``
package (its sources, as one archive: resources/flexbeam_model.zip), the slave package (fmu_src/flexbeam_fmu) with pythonfmu's entry
script (fmu_src/flexbeam_slave.py) and pythonfmu's package (one archive of both:
resources/flexbeam_python.zip, the slave package's bootstrap files beside it),
resources/flexbeam_runtime.cfg and
resources/requirements.txt (the packages it imports where it runs, with the versions
it is compatible with: fmu_src/flexbeam_fmu/requirements.py). Its modelName is the
scene name, its modelIdentifier :func:`model_identifier` of it (the same name for every
shipped scene). It supports fmi2Get/SetFMUstate and state serialization. The build
reads fmu_src/ beside this file, so it runs from a checkout (installed with
``pip install -e``).

The linux64 binary is the project's runtime (fmu_src/runtime/*.c, compiled here with
the C compiler $CC, default cc, against this Python's headers; it links no libpython).
flexbeam_runtime.cfg records the slave package's unique name and this interpreter
(its libpython, home and site-packages), which a host that runs no Python starts;
$FLEXBEAM_PYTHON at run time names another. The FMU also carries the numba cache
the build compiled for the scene's configuration (resources/flexbeam_numba_cache.tar.xz;
none of the others the builder's cache holds), which a user's empty cache
starts from: the kernels of the scene's own solver.method, and with --methods those of
the methods listed (``all``: every one), so that a sweep or a master that switches
solver.method compiles nothing. Any other method is compiled on first use, once per
machine: the kernel cache is shared by every process of the user (the first to need a
method compiles it, the others wait for it and load it). Without a compiler or Python headers the
build warns and keeps pythonfmu's binary (fmi2Discard or fmi2Fatal for every failure;
a native host then needs LD_PRELOAD and PYTHONHOME). The win64 binary is pythonfmu's.
The build checks the result with fmpy.validation.validate_fmu and fails (exit 1, no
FMU left behind) if it reports anything.

FMI 3.0: the same resources (the staged files above, without pythonfmu's entry script
and package), a modelDescription.xml the project writes from the same variable table
(flexbeam_fmu/description.py: fmi3_model_description) and the runtime as
binaries/x86_64-linux/<model identifier>.so, which needs the compiler (there is no
fallback binary: pythonfmu has none for FMI 3.0).
"""
import argparse
import hashlib
import importlib.metadata
import importlib.util
import io
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import tempfile
import tomllib
import unicodedata
import uuid
import xml.etree.ElementTree as ET
import zipfile
from datetime import datetime, timezone
from pathlib import Path

from flexbeam_tools import bundled
from flexbeam_tools.console import closed_pipe_quiet

ROOT = Path(__file__).resolve().parent
FMU_SOURCES = bundled.folder("fmu_src")  # the checkout's, or an installed wheel's copy
SLAVE = FMU_SOURCES / "flexbeam_slave.py"  # pythonfmu's entry script
SLAVE_PACKAGE = FMU_SOURCES / "flexbeam_fmu"  # the slave class and its helpers
RUNTIME_SOURCES = sorted((FMU_SOURCES / "runtime").glob("*.c"))
MODEL = ROOT / "model"
DEFAULT_SCENE = bundled.folder("scenes") / "two_link.toml"
SCENE_FILE = "flexbeam_scene.toml"  # the name the slave reads (flexbeam_fmu.slave.SCENE_FILE)
RUNTIME_CONFIG = "flexbeam_runtime.cfg"  # read by fmu_src/runtime (embed.c, fmi2.c)
SOURCES_ONLY = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc")
#: the longest modelIdentifier. It names the binaries (binaries/linux64/<id>.so), and
#: hosts build file names and C function prefixes from it: a 300-character scene name
#: gave a binary file name longer than a file name may be (255 bytes), and FMPy could
#: not unpack the FMU ("[Errno 36] File name too long"). 64 leaves room to spare.
MAX_IDENTIFIER = 64
C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")  # ASCII only, as C has it


class BuildError(RuntimeError):
    pass


INTERFACES = ("cs", "me")  # co-simulation, Model Exchange
FMI_VERSIONS = (2, 3)
#: the folder of the runtime in an FMU, by FMI version
BINARIES = {2: "binaries/linux64", 3: "binaries/x86_64-linux"}


def build_fmu(scene_path=DEFAULT_SCENE, out=None, validate=True, model_package=MODEL,
              settings=None, interfaces=INTERFACES, fmi_version=2, methods=(), report=None):
    """Build the FMU of ``scene_path`` (with the ``model`` sources of ``model_package``,
    default this checkout's) with the parameters ``settings`` ({name: value}, as the
    command line's --set: the FMU's scene, its parameters' start values), the FMI
    ``interfaces`` (of INTERFACES; co-simulation is always one) and ``fmi_version`` (2
    or 3), carrying the compiled kernels of the scene's solver.method and of
    ``methods``; returns its path. ``report(text)`` hears what each phase does."""
    import model

    report = report or (lambda text: None)

    if not SLAVE.is_file():
        raise BuildError(f"{SLAVE} is missing: building an FMU needs the FMU's sources, "
                         f"fmu_src/ of the checkout beside build_fmu.py or the copy an "
                         f"installed package carries. Fix: reinstall the package (pip "
                         f"install <checkout>, or -e for an editable install)")
    settings = dict(settings or {})
    scene_path = bundled.scene_file(scene_path)  # a bundled scene by its name
    scene = model.load_scene(scene_path, overrides=settings)  # SceneError: says what to fix
    unknown = set(interfaces) - set(INTERFACES)
    if unknown or "cs" not in interfaces:
        raise BuildError(f"interfaces {', '.join(interfaces)}: give cs (co-simulation only) "
                         f"or cs,me (with Model Exchange)")
    if fmi_version not in FMI_VERSIONS:
        raise BuildError(f"FMI version {fmi_version}: give 2 (FMI 2.0) or 3 (FMI 3.0)")
    identifier = model_identifier(scene.name)
    default = f"{identifier}.fmu" if fmi_version == 2 else f"{identifier}-fmi3.fmu"
    out = Path(out) if out else Path("build") / default
    if out.suffix != ".fmu":
        raise BuildError(f"{out}: the output file must end in .fmu")
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="flexbeam_build_") as tmp:
        staging = Path(tmp)
        report(f"staging {scene.name}: the scene, the model and slave packages")
        files = stage(staging, scene_path, settings, interfaces, model_package)
        report(f"instantiating the slave for the model description (its first instance: "
               f"the kernels of {scene.solver.method} for {scene.name})")
        if fmi_version == 2:
            from pythonfmu.builder import FmuBuilder
            built = Path(FmuBuilder.build_FMU(SLAVE, dest=out, project_files=files,
                                              canGetAndSetFMUstate=True,
                                              canSerializeFMUstate=True))
        else:
            report("compiling the runtime (the FMU's binary)")
            built = package_fmi3(staging, files, out, identifier)
        compile_methods(staging, settings, [m for m in methods if m != scene.solver.method],
                        report, exchange="me" in interfaces)
        configuration = kernel_configuration(staging, settings)
    if fmi_version == 2:
        set_model_identifier(built, scene.name, identifier)
        describe_fmi2(built)
        report("compiling the runtime (the FMU's binary)")
        install_runtime(built, identifier)
    report("adding the compiled kernels")
    add_compiled_cache(built, configuration)
    pack_resources(built)
    if validate:
        report("validating (fmpy.validation)")
        problems = validate_fmu(built)
        if problems:
            built.unlink()
            raise BuildError(f"{built} failed validation (removed):\n  " + "\n  ".join(problems))
    return built


def compile_methods(staging, settings, methods, report, exchange=False):
    """Compile the kernels of each of ``methods`` for the staged scene, and with
    ``exchange`` those of Model Exchange (the build's slave is a co-simulation instance,
    which binds them on first use only), into the cached copy of the model package the
    FMU's slave imports (which add_compiled_cache ships)."""
    if not methods and not exchange:
        return
    import numpy as np
    package = slave_module("loader").import_model(staging)
    model = package.assemble(package.load_scene(staging / SCENE_FILE, overrides=settings))
    for method in methods:
        report(f"compiling the kernels for {method} (--methods)")
        package.Simulation(model, method=method)
    if exchange:
        sim = package.Simulation(model)
        n = sim.n_continuous
        package.ExchangeView(sim, np.zeros(n), np.zeros(n), np.zeros(1),
                             np.zeros(len(package.gap_names(model))))


def kernel_configuration(staging, settings):
    """The configuration the staged scene's kernels are compiled for (model.physics.parts),
    as the cached copy of the model package the FMU's slave imports decides it."""
    package = slave_module("loader").import_model(staging)
    parts = importlib.import_module(f"{package.__name__}.physics.parts")
    return parts.configuration(package.load_scene(staging / SCENE_FILE, overrides=settings))


def stage(staging, scene_path, settings, interfaces, model_package):
    """The FMU's resources in the folder ``staging``: the model sources, the slave package,
    the scene, flexbeam_runtime.cfg and requirements.txt; returns their paths."""
    shutil.copytree(model_package, staging / "model", ignore=SOURCES_ONLY)
    shutil.copytree(SLAVE_PACKAGE, staging / SLAVE_PACKAGE.name, ignore=SOURCES_ONLY)
    shutil.copy2(scene_path, staging / SCENE_FILE)
    (staging / RUNTIME_CONFIG).write_text(
        "\n".join(runtime_config(staging, settings, interfaces)) + "\n")
    requirements = slave_module("requirements")
    (staging / requirements.FILE).write_text(
        "\n".join(requirements.requirement_lines(supported_minimums())) + "\n")
    return [staging / "model", staging / SCENE_FILE, staging / SLAVE_PACKAGE.name,
            staging / RUNTIME_CONFIG, staging / requirements.FILE]


def package_fmi3(staging, files, out, identifier):
    """The FMI 3.0 FMU ``out``: the staged ``files`` as its resources, the model
    description written from the slave's variable table, the runtime as its binary."""
    resources = sorted(p for f in files for p in ([f] if f.is_file() else f.rglob("*"))
                       if p.is_file())  # before the slave runs (it writes bytecode there)
    slave, description, categories = staged_slave(staging)
    xml = description.fmi3_model_description(
        slave.variables, slave.scene, identifier, f"{{{uuid.uuid4()}}}",
        {name: text.replace("fmi2", "fmi3") for name, text in categories.items()},
        datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"), version(),
        exchange=slave.exchange)
    with tempfile.TemporaryDirectory(prefix="flexbeam_runtime_") as tmp:
        runtime = Path(tmp) / "runtime.so"
        problem = compile_runtime(runtime)
        if problem:
            raise BuildError(f"cannot compile the FMU runtime, the binary of an FMI 3.0 FMU: "
                             f"{problem.strip()}. Fix: a C compiler (cc, or $CC) and this "
                             f"Python's headers (python3-dev)")
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", xml)
            binary = zipfile.ZipInfo(f"{BINARIES[3]}/{identifier}.so",
                                     datetime.now().timetuple()[:6])
            binary.compress_type, binary.external_attr = zipfile.ZIP_DEFLATED, 0o755 << 16
            z.writestr(binary, runtime.read_bytes())
            for path in resources:
                z.write(path, f"resources/{path.relative_to(staging).as_posix()}")
    return out


def staged_slave(staging):
    """(slave, its description module, its log categories) of the staged resources, made as
    the runtime makes one: its model package imported as the FMU imports it (so that the
    kernels it compiles are the ones add_compiled_cache ships), the slave package under a
    name of the build's own, dropped again."""
    name = "flexbeam_build_slave"
    slave_module("loader").import_package(name, staging / SLAVE_PACKAGE.name)
    try:
        module = importlib.import_module(f"{name}.slave")
        return (module.Slave(str(staging), "build", "cs"),
                importlib.import_module(f"{name}.description"), module.LOG_CATEGORIES)
    finally:
        for key in [k for k in sys.modules if k == name or k.startswith(name + ".")]:
            del sys.modules[key]


def model_identifier(scene_name):
    """The FMU's modelIdentifier for a scene name: the name itself if it is an ASCII C
    identifier of at most MAX_IDENTIFIER characters (every shipped scene). Otherwise
    its ASCII letters and digits (accents dropped: ``ü`` -> ``u``), every other run of
    characters one ``_``, cut to fit, then ``_`` and 8 hex digits of the name's sha256,
    so that names that differ keep different identifiers: ``ß_ünï`` -> ``uni_<hex>``.
    The name itself stays the modelName."""
    if C_IDENTIFIER.fullmatch(scene_name) and len(scene_name) <= MAX_IDENTIFIER:
        return scene_name
    letters = "".join(c for c in unicodedata.normalize("NFKD", scene_name)
                      if not unicodedata.combining(c))
    stem = re.sub(r"[^A-Za-z0-9]+", "_", letters).strip("_")
    if not stem or stem[0].isdigit():
        stem = f"scene_{stem}".rstrip("_")
    digest = hashlib.sha256(scene_name.encode("utf-8")).hexdigest()[:8]
    return f"{stem[:MAX_IDENTIFIER - len(digest) - 1].rstrip('_')}_{digest}"


def set_model_identifier(fmu, name, identifier):
    """pythonfmu names the modelIdentifier and the binaries after the slave's modelName
    (the scene name): give them ``identifier`` instead; the name stays the modelName."""
    if identifier == name:
        return

    def renamed(filename, data):
        if filename == "modelDescription.xml":
            root = ET.fromstring(data)
            for interface in ("CoSimulation", "ModelExchange"):
                if root.find(interface) is not None:
                    root.find(interface).set("modelIdentifier", identifier)
            return filename, ET.tostring(root, encoding="UTF-8", xml_declaration=True)
        folder, _, file = filename.rpartition("/")
        stem, dot, suffix = file.rpartition(".")
        if folder.startswith("binaries/") and stem == name:
            return f"{folder}/{identifier}{dot}{suffix}", data
        return filename, data

    rewrite_zip(fmu, renamed)


def version():
    """The project's version (pyproject.toml's: model.__version__)."""
    import model
    return model.__version__


def describe_fmi2(fmu):
    """The project's attributes in the FMI 2.0 modelDescription.xml pythonfmu wrote: the
    version and generationTool (pythonfmu names itself there; the runtime is the
    project's), the DefaultExperiment's tolerance (ME_TOLERANCE)."""
    description = slave_module("description")

    def described(filename, data):
        if filename != "modelDescription.xml":
            return filename, data
        root = ET.fromstring(data)
        root.set("version", version())
        root.set("generationTool", description.generation_tool(version()))
        experiment = root.find("DefaultExperiment")
        if experiment is None:
            experiment = ET.SubElement(root, "DefaultExperiment")
        experiment.set("tolerance", repr(ME_TOLERANCE))
        return filename, ET.tostring(root, encoding="UTF-8", xml_declaration=True)

    rewrite_zip(fmu, described)


def rewrite_zip(fmu, edit):
    """Rewrite the archive ``fmu`` with ``edit(filename, data) -> (filename, data)``
    applied to every file (each keeps its date, attributes and compression)."""
    with tempfile.TemporaryDirectory(prefix="flexbeam_zip_") as tmp:
        rebuilt = Path(tmp) / "fmu.zip"
        with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(rebuilt, "w") as dst:
            for item in src.infolist():
                filename, data = edit(item.filename, src.read(item))
                info = zipfile.ZipInfo(filename, item.date_time)
                info.compress_type, info.external_attr = item.compress_type, item.external_attr
                dst.writestr(info, data)
        shutil.move(rebuilt, fmu)


def supported_minimums():
    """{package: the lowest version pyproject.toml requires} for the FMU's run-time
    packages (``"numpy>=1.26"`` -> ``{"numpy": "1.26"}``): the checkout's pyproject.toml,
    else the installed package's requirements (the same list)."""
    if (ROOT / "pyproject.toml").is_file():
        with open(ROOT / "pyproject.toml", "rb") as f:
            dependencies = tomllib.load(f)["project"]["dependencies"]
    else:
        dependencies = importlib.metadata.requires("flexbeam-fmu") or []
    found = (re.fullmatch(r"([A-Za-z0-9_.-]+)>=([0-9.]+)", d.replace(" ", "")) for d in dependencies)
    return dict(m.groups() for m in found if m)


def slave_module(name):
    """The slave package's module ``name`` (fmu_src/flexbeam_fmu/<name>.py), loaded from
    its file alone: in an FMU the package runs under another name, and these modules
    import nothing of it."""
    spec = importlib.util.spec_from_file_location(f"flexbeam_build_{name}",
                                                  SLAVE_PACKAGE / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: the relative tolerance the FMU declares in its DefaultExperiment, for Model Exchange
#: masters (measured: flexbeam_fmu/description.py, benchmarks/results/me_tolerance.txt)
ME_TOLERANCE = slave_module("description").ME_TOLERANCE


def package_name(folder):
    """The slave package's import name in the FMU: unique to its sources, so that two
    FMUs built from different sources can run in one process."""
    h = hashlib.sha256()
    for path in sorted(Path(folder).rglob("*.py")):
        h.update(path.relative_to(folder).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return f"flexbeam_fmu_{h.hexdigest()[:12]}"


def runtime_config(staging, settings, interfaces):
    """The lines of flexbeam_runtime.cfg: the slave, the interfaces, the scene's --set,
    and the interpreter that builds."""
    record_lines = slave_module("interpreter").record_lines
    lines = [f"slave.package={package_name(staging / SLAVE_PACKAGE.name)}",
             f"model.digest={slave_module('loader').source_digest(staging / 'model')}",
             f"fmu.interfaces={' '.join(i for i in INTERFACES if i in interfaces)}",
             f"scene.set={json.dumps(settings, sort_keys=True)}"]
    try:
        lines += record_lines()
    except SystemExit as exc:  # no shared libpython: Python hosts only
        print(f"build_fmu: warning: {exc}", file=sys.stderr)
    return lines


def compile_runtime(target, flags=()):
    """Compile fmu_src/runtime into ``target`` (with extra compiler ``flags``, e.g. for
    AddressSanitizer); the compiler's message on failure."""
    import fmpy
    command = [os.environ.get("CC", "cc"), "-shared", "-fPIC", "-O2", *flags, "-fvisibility=hidden",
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
    binary = f"{BINARIES[2]}/{identifier}.so"
    with tempfile.TemporaryDirectory(prefix="flexbeam_runtime_") as tmp:
        runtime = Path(tmp) / "runtime.so"
        problem = compile_runtime(runtime)
        if problem:
            print(f"build_fmu: warning: cannot compile the FMU runtime ({problem.strip()}); "
                  f"the FMU keeps pythonfmu's binary, which reports failures as fmi2Discard or "
                  f"fmi2Fatal", file=sys.stderr)
            return
        compiled = runtime.read_bytes()
        rewrite_zip(fmu, lambda filename, data: (filename, compiled if filename == binary else data))


def add_compiled_cache(fmu, configuration):
    """Ship the kernels the build compiled for ``configuration`` (the scene's): pythonfmu's
    builder instantiates the slave, which compiles them in the cached copy of these
    sources; a user's first run then starts from them (fmu_src/flexbeam_fmu/loader.py)."""
    loader = slave_module("loader")
    with zipfile.ZipFile(fmu) as z:
        sources = {n[len("resources/model/"):]: z.read(n) for n in z.namelist()
                   if n.startswith("resources/model/") and n.endswith(".py")}
    with tempfile.TemporaryDirectory(prefix="flexbeam_seed_") as tmp:
        for name, data in sources.items():
            (Path(tmp) / name).parent.mkdir(parents=True, exist_ok=True)
            (Path(tmp) / name).write_bytes(data)
        copy = loader.cache_root() / f"model-{loader.source_digest(tmp)}" / "model"
    files = compiled_cache(copy, configuration, loader.FIXED_MTIME) if copy.is_dir() else {}
    if not files:
        return
    with zipfile.ZipFile(fmu, "a", zipfile.ZIP_STORED) as z:  # compressed already
        z.writestr(zipfile.ZipInfo(f"resources/{loader.SEED}", datetime.now().timetuple()[:6]),
                   seed_archive(files))


def seed_archive(files):
    """The bytes of the loader's SEED of ``files`` ({name: bytes}): one tar, sorted, its
    dates 0 (TarInfo's), in one LZMA stream (loader.SEED says what that saves)."""
    packed = io.BytesIO()
    with tarfile.open(fileobj=packed, mode="w:xz", preset=9) as t:
        for name, data in sorted(files.items()):
            info = tarfile.TarInfo(name)
            info.size = len(data)
            t.addfile(info, io.BytesIO(data))
    return packed.getvalue()


def pack_resources(fmu):
    """Replace the FMU's resources/model/, resources/flexbeam_fmu/ and resources/pythonfmu/
    by two archives (deflated inside, stored in the FMU), since a master unpacks the whole
    FMU at every run and each file costs it 0.15 ms (fmpy.extract and shutil.rmtree,
    measured on two_link's FMU: 29 files were 6 ms of a 16 ms run): the loader's ARCHIVE
    of the model's sources (their paths in the package) and its PACKAGES of the slave
    package and pythonfmu's (paths under flexbeam_fmu/ and pythonfmu/), the slave
    package's BOOTSTRAP files staying beside it too. An archive is the same bytes for the
    same sources (sorted, one fixed date)."""
    loader = slave_module("loader")
    archives = {loader.ARCHIVE: (("resources/model/",), "resources/model/"),
                loader.PACKAGES: (("resources/flexbeam_fmu/", "resources/pythonfmu/"),
                                  "resources/")}
    kept = {f"resources/flexbeam_fmu/{name}" for name in loader.BOOTSTRAP}
    packed_folders = tuple(f for folders, _ in archives.values() for f in folders)
    with tempfile.TemporaryDirectory(prefix="flexbeam_zip_") as tmp:
        rebuilt = Path(tmp) / "fmu.zip"
        with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(rebuilt, "w") as dst:
            items = src.infolist()
            for archive, (folders, root) in archives.items():
                inside = sorted((i for i in items if i.filename.startswith(folders)
                                 and not i.is_dir()), key=lambda i: i.filename)
                packed = io.BytesIO()
                with zipfile.ZipFile(packed, "w") as z:
                    for item in inside:
                        info = zipfile.ZipInfo(item.filename[len(root):], (1980, 1, 1, 0, 0, 0))
                        info.compress_type = zipfile.ZIP_DEFLATED
                        z.writestr(info, src.read(item))
                dst.writestr(zipfile.ZipInfo(f"resources/{archive}",
                                             datetime.now().timetuple()[:6]), packed.getvalue())
            for item in items:  # last: writing an entry changes its ZipInfo
                if not item.filename.startswith(packed_folders) or item.filename in kept:
                    dst.writestr(item, src.read(item))
        shutil.move(rebuilt, fmu)


def compiled_cache(folder, configuration, fixed_mtime):
    """{<folder in the package>/<file>: bytes}: the numba cache of the cached copy
    ``folder`` cut down to ``configuration``, if its sources carry the loader's fixed
    mtimes (else its entries would not match elsewhere). The copy's cache holds what
    every process of these sources compiled there, other scenes' configurations too (a
    two_link_torque FMU carried 11.2 MB of them, against 3 MB of its own): each index
    (.nbi) keeps the entries whose signature has this configuration or none (the helpers
    every configuration shares), with the data files (.nbc) they name; and the digest of
    the sources (model.physics.compiled) beside them."""
    import pickle

    from numba.core.serialize import dumps

    folder = Path(folder)
    if any(p.stat().st_mtime != fixed_mtime for p in folder.rglob("*.py")):
        return {}
    files = {}
    for index in sorted(folder.rglob("__pycache__/*.nbi")):
        with open(index, "rb") as f:  # numba.core.caching.IndexDataCacheFile's format
            version = pickle.load(f)
            stamp, overloads = pickle.loads(f.read())
        kept = {key: data for key, data in overloads.items()
                if set(_configurations(key[0])) <= {configuration.key}
                and (index.parent / data).is_file()}
        if not kept:
            continue
        place = index.parent.parent.relative_to(folder)
        files[(place / index.name).as_posix()] = pickle.dumps(version, protocol=-1) + \
            dumps((stamp, kept))
        for data in sorted(set(kept.values())):
            files[(place / data).as_posix()] = (index.parent / data).read_bytes()
    digest = folder / "__pycache__" / "sources.sha256"
    if files and digest.is_file():
        files[digest.name] = digest.read_bytes()
    return files


def _configurations(numba_types):
    """The keys of the configurations (model.physics.compiled.ConfigurationType) in a
    signature's types, their fields' included (the model's arrays carry one, passed by
    reference: model.physics.compiled.Reference)."""
    for t in numba_types:
        if hasattr(t, "configuration"):
            yield t.key
        if hasattr(t, "tuple_type"):
            yield from _configurations((t.tuple_type,))
        fields = getattr(t, "types", None)
        if isinstance(fields, tuple):
            yield from _configurations(fields)


def validate_fmu(path):
    """fmpy.validation.validate_fmu's messages (empty: valid)."""
    from fmpy.validation import validate_fmu as fmpy_validate
    return [str(p) for p in fmpy_validate(str(path))]


@closed_pipe_quiet
def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    parser.add_argument("scene", nargs="?", default=str(DEFAULT_SCENE),
                        help="scene file (TOML), or a bundled scene's name (flexbeam scenes "
                             "lists them; default two_link)")
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    parser.add_argument("-o", "--output",
                        help="FMU file (default build/<model identifier>.fmu)")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE",
                        help="set a parameter in the FMU's scene, e.g. --set "
                             "beam1.elements=16 (repeatable)")
    parser.add_argument("--interfaces", default="cs,me", metavar="LIST",
                        help="cs: co-simulation only; cs,me (default): with Model Exchange")
    parser.add_argument("--fmi-version", type=int, choices=FMI_VERSIONS, default=2,
                        help="the FMI version of the FMU: 2 (default, FMI 2.0) or 3 (FMI 3.0)")
    parser.add_argument("--cross-check", metavar="DIR",
                        help="also write the FMI Cross-Check tree of the FMU under DIR "
                             "(fmus/<FMI version>/<cs|me>/<platform>/flexbeam-fmu/<version>/"
                             "<model>/: the FMU, its reference result, inputs, options and "
                             "ReadMe)")
    parser.add_argument("--methods", default="", metavar="LIST",
                        help="also carry the compiled kernels of these solver.method values "
                             "(comma-separated, or all), for masters and sweeps that switch "
                             "methods (default: the scene's only)")
    args = parser.parse_args(argv)
    import model
    from model.scene.schema import METHODS
    from flexbeam_tools.cli import parse_settings
    methods = list(METHODS) if args.methods.strip() == "all" else \
        [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        print(f"build_fmu: --methods {', '.join(unknown)}: not a solver.method; give some of "
              f"{', '.join(METHODS)}, or all", file=sys.stderr)
        return 1
    try:
        path = build_fmu(args.scene, args.output, settings=parse_settings(args.set),
                         interfaces=tuple(i.strip() for i in args.interfaces.split(",")),
                         fmi_version=args.fmi_version, methods=methods,
                         report=lambda text: print(f"flexbeam-build: {text}", file=sys.stderr,
                                                   flush=True))
    except (model.SceneError, BuildError) as exc:
        print(f"build_fmu: {exc}", file=sys.stderr)
        return 1
    print(f"built {path} (FMI {args.fmi_version}.0, {path.stat().st_size / 1e3:.0f} kB, "
          f"validate_fmu: no problems)")
    if args.cross_check:
        from flexbeam_tools.cross_check import write_cross_check
        for folder in write_cross_check(path, args.cross_check):
            print(f"wrote {folder}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
