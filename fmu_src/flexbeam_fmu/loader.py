"""The FMU's bootstrap and its imports: the slave package and the ``model`` package, each
under a module name unique to its sources, once per process, from folders numba can
cache in.

Bootstrap. The runtime (fmu_src/runtime) runs this file by path and calls
:func:`load_slave`, which imports the slave package of the resources under the name
flexbeam_runtime.cfg gives and returns its ``Slave`` class. Both that import and
:func:`import_model` run under one lock per process (kept in ``sys.modules``, so that
every copy of this file, of every FMU in the process, shares it): threads that
instantiate at once wait for the first, and never see a module half executed.

Compiled code: numba caches are keyed to the source path and mtime, and every FMU
instance is unpacked to a new folder. So the ``model`` package of the resources (one
archive, ARCHIVE) is unpacked once to a per-user cache folder named after the sha256 of
its sources
(``$XDG_CACHE_HOME/flexbeam/model-<sha256>``, default ``~/.cache/flexbeam/...``) and
imported from there: its numba cache then survives. Where that folder cannot be
written (a read-only home, a container), a private one in the temporary folder
(``<tmp>/flexbeam-<uid>/``) takes its place; where nothing can be written, the
package is imported from the resources and numba compiles without caching. Which one
was used is said once per process (:func:`take_notes`).

Seeding: numba keys its cache entries to each source file's mtime (and size), which
unzipping and copying do not keep. So every cached copy gets the same fixed mtimes,
and an FMU can carry the compiled cache of its build (``resources/flexbeam_numba_cache.tar.xz``,
written by build_fmu.py; one file, so that unpacking the FMU stays cheap): a new
cached copy starts with it, and a machine whose CPU matches the build's compiles
nothing (numba compiles what does not match).

Names: the package is imported as ``flexbeam_model_<first 12 hex digits>``, never as
``model``. A user's own ``model`` package, the project checkout, or a second FMU built
from other sources in the same process each keep their own code (every import inside
the package is relative, so it runs under any name).
"""
import collections
import importlib
import importlib.machinery
import importlib.util
import os
import shutil
import sys
import tarfile
import tempfile
import threading
import types
import zipfile
import zipimport
from pathlib import Path

try:
    from lzma import LZMAError
except ImportError:  # a Python built without lzma: tarfile raises CompressionError instead
    LZMAError = RuntimeError

PREFIX = "flexbeam_model_"
#: in the resources: <folder in model>/<numba cache file>, one LZMA stream over all of them
#: (a tar): two_link's 8.3 MB of kernels (115 files) were 1.78 MB as a zip of LZMA members,
#: 1.02 MB so (the kernels of one scene share most of their bytes), which every unpacking
#: of the FMU writes (fmpy.extract: 1.2 ms a MB); the loader inflates them once per machine
SEED = "flexbeam_numba_cache.tar.xz"
#: the model package's sources in the resources, one archive (build_fmu.py packs them): a
#: master unpacks the FMU at every run (fmpy.simulate_fmu), and its 47 files were 4.5 ms
#: of unpacking and removing of the 24 ms a run of two_link cost (measured with fmpy's
#: extract and shutil.rmtree, two_link's FMU); the loader unpacks them once per machine
ARCHIVE = "flexbeam_model.zip"
#: the slave package and pythonfmu's, one archive in the resources (build_fmu.py packs it):
#: the runtime imports the slave package from it, pythonfmu's binaries find both in it
#: (fmu_src/flexbeam_slave.py puts it on the path). Beside it stay as files what runs
#: before anything is imported: the bootstrap (this file), interpreter.py and
#: requirements.py (BOOTSTRAP)
PACKAGES = "flexbeam_python.zip"
BOOTSTRAP = ("loader.py", "interpreter.py", "requirements.py")
FIXED_MTIME = 1_600_000_000  # the sources' mtime in every cached copy (2020-09-13)
SHARED = "flexbeam_process"  # the sys.modules entry of what this process shares


def _shared():
    """The process's one lock and notes, whichever copy of this file asks first."""
    shared = sys.modules.get(SHARED)
    if shared is None:
        fresh = types.ModuleType(SHARED, "the flexbeam FMUs' import lock and notes")
        fresh.lock = threading.RLock()
        fresh.models = {}  # resources/model folder -> its imported package
        fresh.notes = []  # what import_model has to say, until an instance says it
        shared = sys.modules.setdefault(SHARED, fresh)  # atomic: one of them wins
    return shared


def load_slave(resources, package):
    """The ``Slave`` class of the slave package in ``resources`` (imported once per process
    as ``package``: from the archive PACKAGES, or a folder flexbeam_fmu, the build's
    staging). ImportError with the fix if the Python lacks what the FMU needs."""
    with _shared().lock:
        module = sys.modules.get(package)
        if module is None:
            folder = Path(resources) / "flexbeam_fmu"
            check = _requirements_check(folder)
            if check is not None:
                problem = check(resources)
                if problem:
                    raise ImportError(problem)
            archive = Path(resources) / PACKAGES
            import_package(package, archive / "flexbeam_fmu" if archive.is_file() else folder)
        return importlib.import_module(package + ".slave").Slave


def runtime_setting(resources, key, default=None):
    """The value of ``key=value`` in resources/flexbeam_runtime.cfg (build_fmu.py writes
    it), or ``default``."""
    try:
        text = (Path(resources) / "flexbeam_runtime.cfg").read_text(encoding="utf-8")
    except OSError:
        return default
    for line in text.splitlines():
        name, sep, value = line.partition("=")
        if sep and name == key:
            return value
    return default


def _requirements_check(folder):
    """requirements.check of the slave package, loaded by path (None if it has none)."""
    path = Path(folder) / "requirements.py"
    if not path.is_file():
        return None
    spec = importlib.util.spec_from_file_location("flexbeam_requirements", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.check_requirements


def source_digest(package_dir):
    """model.physics.compiled.source_digest, loaded from the file alone: the package itself
    must not be imported before it is in its final place."""
    spec = importlib.util.spec_from_file_location("flexbeam_compiled_digest",
                                                  Path(package_dir) / "physics" / "compiled.py")
    compiled = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(compiled)
    return compiled.source_digest(package_dir)


def cache_root():
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "flexbeam"


def private_root():
    """<tmp>/flexbeam-<uid>: made for this user only; None if it cannot be (not ours, or
    a link someone else placed there)."""
    root = Path(tempfile.gettempdir()) / f"flexbeam-{os.getuid()}"
    try:
        root.mkdir(mode=0o700, exist_ok=True)
        info = os.lstat(root)
    except OSError:
        return None
    if not root.is_dir() or root.is_symlink() or info.st_uid != os.getuid():
        return None
    return root


def model_sources(resources):
    """The model package the resources carry: the archive ARCHIVE, or a folder ``model``
    (an FMU of an older build, the build's own staging)."""
    archive = Path(resources) / ARCHIVE
    return archive if archive.is_file() else Path(resources) / "model"


def copy_sources(sources, target):
    """The package ``sources`` (a folder, or an archive ARCHIVE) copied to the new folder
    ``target``, without compiled files."""
    if Path(sources).is_file():
        with zipfile.ZipFile(sources) as z:
            z.extractall(target)  # names with .. or a root are kept inside target
    else:
        shutil.copytree(sources, target, copy_function=shutil.copy2,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


def cached_model_dir(package_dir, digest=None, seed=None, root=None):
    """A folder under ``root`` (default cache_root()) holding a copy of ``package_dir`` (a
    folder or an archive, see copy_sources; as ``model/``) that stays put, so that numba's
    cache next to it stays valid, seeded
    from the compiled cache in ``seed`` (if any). Written atomically (copy to a temporary
    folder, then rename); a concurrent process that renamed first wins, and its copy is
    used. OSError if the copy cannot be made, or numba could not write its cache there."""
    final = (cache_root() if root is None else Path(root)) / \
        f"model-{digest or source_digest(package_dir)}"
    if not (final / "model" / "__init__.py").is_file():
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{final.name[:18]}-", dir=final.parent))
        try:
            copy_sources(package_dir, tmp / "model")
            fix_mtimes(tmp / "model")
            if seed is not None and Path(seed).is_file():
                _seed(tmp / "model", seed)
            try:
                os.rename(tmp, final)
            except OSError:
                if not (final / "model" / "__init__.py").is_file():
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    fix_mtimes(final / "model")  # a copy made before the mtimes were fixed
    _check_cache_writable(final / "model")
    return final


def seed_files(seed):
    """{<folder in the package>/<file>: bytes} of the compiled cache ``seed`` (a path or a
    binary file; SEED's format: a tar, LZMA-compressed; its regular files only)."""
    with (tarfile.open(fileobj=seed, mode="r:xz") if hasattr(seed, "read") else
          tarfile.open(seed, "r:xz")) as t:
        return {m.name: t.extractfile(m).read() for m in t if m.isfile()}


def _seed(package, seed):
    """Unpack the compiled cache ``seed`` (<folder in the package>/<file>) into the
    package's __pycache__ folders. A seed this Python cannot read (one built without the
    lzma module, a damaged file) only means compiling: nothing is unpacked."""
    try:
        files = seed_files(seed)
    except (tarfile.TarError, RuntimeError, EOFError, ValueError, LZMAError):
        return
    for name, data in files.items():
        folder, _, file = name.rpartition("/")
        target = Path(package) / folder / "__pycache__"
        target.mkdir(exist_ok=True)
        (target / file).write_bytes(data)


def fix_mtimes(folder):
    for path in Path(folder).rglob("*.py"):
        if path.stat().st_mtime != FIXED_MTIME:
            os.utime(path, (FIXED_MTIME, FIXED_MTIME))


def _check_cache_writable(folder):
    """OSError unless numba can write its cache files beside every source folder of the
    package (it refuses to compile a cached function it cannot cache)."""
    for sub in {p.parent for p in Path(folder).rglob("*.py")}:
        cache = sub / "__pycache__"
        cache.mkdir(exist_ok=True)
        with tempfile.TemporaryFile(dir=cache):
            pass


def model_folder(package, digest, seed):
    """(the folder to import the model package from, a note on the cache or None): the
    per-user cache, else the private temporary one, else the resources themselves with
    numba's caching off (FLEXBEAM_NO_CACHE, read by model.physics.compiled)."""
    tried = []
    for root in (cache_root(), private_root()):
        if root is None:
            continue
        try:
            folder = cached_model_dir(package, digest, seed, root) / "model"
        except OSError as exc:
            tried.append(f"{root} ({exc.strerror or exc})")
            continue
        if not tried:
            return folder, None
        return folder, (f"the compiled kernels are cached in {root}, since {tried[0]} cannot "
                        f"be written")
    fix = f"make {cache_root()} or the temporary folder writable"
    if Path(package).is_file():  # an archive: unpacked beside itself, in the FMU's folder
        unpacked = Path(package).with_name("model")
        try:
            if not (unpacked / "__init__.py").is_file():
                copy_sources(package, unpacked)
        except OSError as exc:
            raise ImportError(f"no folder to unpack the model package in ({'; '.join(tried)}; "
                              f"{unpacked.parent}: {exc.strerror or exc}). Fix: {fix}") from exc
        package = unpacked
    os.environ["FLEXBEAM_NO_CACHE"] = "1"
    return package, (f"no folder to cache the compiled kernels in ({'; '.join(tried)}): "
                     f"they are compiled afresh in every process (about 20 s). Fix: {fix}")


def import_model(resources):
    """The ``model`` package shipped in ``resources``, imported (once per process and source
    digest) from its cached copy (see model_folder)."""
    shared = _shared()
    sources = model_sources(resources)
    with shared.lock:
        if sources in shared.models:
            return shared.models[sources]
        archive = sources.is_file()
        if not (archive or (sources / "__init__.py").is_file()):
            raise ImportError(f"{resources} holds no model package ({ARCHIVE} or model/): "
                              f"the FMU is incomplete")
        # the build records the digest of the sources it packed (hashing them costs each
        # instance of a newly unpacked FMU a few milliseconds); FMUs of older builds: hashed
        digest = runtime_setting(resources, "model.digest")
        if digest is None and archive:
            raise ImportError(f"{resources}/flexbeam_runtime.cfg records no model.digest for "
                              f"{ARCHIVE}: the FMU is incomplete")
        digest = digest or source_digest(sources)
        name = PREFIX + digest[:12]
        module = sys.modules.get(name)
        if module is None:
            folder, note = model_folder(sources, digest, Path(resources) / SEED)
            module = import_package(name, folder)
            if note is not None:
                shared.notes.append(note)
        shared.models[sources] = module
        return module


#: assembled models a process keeps (by sources, scene and parameters), and the FMUs'
#: variable tables: an FMU instantiated again, by a master's loop of runs or a sweep's
#: cases, assembles nothing (a Model never changes after assembly, nor a table, so
#: instances share them)
KEPT_MODELS = 16


def assembled(key, build):
    """``build()`` (a scene and its model, or a variable table), once per ``key`` per
    process (the last KEPT_MODELS kept)."""
    shared = _shared()
    with shared.lock:
        kept = shared.__dict__.setdefault("assembled", collections.OrderedDict())
        if key in kept:
            kept.move_to_end(key)
            return kept[key]
    value = build()  # outside the lock: another thread may assemble meanwhile
    with shared.lock:
        kept[key] = value
        while len(kept) > KEPT_MODELS:
            kept.popitem(last=False)
    return value


def take_notes():
    """What import_model had to say (about the cache), each once per process."""
    with _shared().lock:
        notes = _shared().notes
        taken, notes[:] = list(notes), []
    return taken


def import_package(name, folder):
    """Import the package in ``folder`` as ``name`` (its submodules as ``name.x``): a
    folder, or one inside a zip archive (``<archive>/flexbeam_fmu``), whose modules
    zipimport reads (it finds them by the last part of their names)."""
    if (Path(folder) / "__init__.py").is_file():
        spec = importlib.util.spec_from_file_location(name, Path(folder) / "__init__.py",
                                                      submodule_search_locations=[str(folder)])
        run = spec.loader.exec_module
    else:
        code = zipimport.zipimporter(str(folder)).get_code("__init__")
        spec = importlib.machinery.ModuleSpec(name, None, origin=f"{folder}/__init__.py",
                                              is_package=True)
        spec.submodule_search_locations = [str(folder)]

        def run(module):
            exec(code, module.__dict__)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        run(module)
    except BaseException:
        for key in [k for k in sys.modules if k == name or k.startswith(name + ".")]:
            del sys.modules[key]
        raise
    return module
