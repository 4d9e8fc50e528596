"""Importing an FMU's ``model`` package: from a content-addressed cache folder, under a
module name unique to its sources.

Compiled code: numba caches are keyed to the source path and mtime, and every FMU
instance is unpacked to a new folder. So the ``model`` package of the resources is
copied once to a per-user cache folder named after the sha256 of its sources
(``$XDG_CACHE_HOME/flexbeam/model-<sha256>``, default ``~/.cache/flexbeam/...``) and
imported from there: its numba cache then survives.

Seeding: numba keys its cache entries to each source file's mtime (and size), which
unzipping and copying do not keep. So every cached copy gets the same fixed mtimes,
and an FMU can carry the compiled cache of its build (``resources/flexbeam_numba_cache.zip``,
written by build_fmu.py; one file, so that unpacking the FMU stays cheap): a new
cached copy starts with it, and a machine whose CPU
matches the build's compiles nothing (numba compiles what does not match).

Names: the package is imported as ``flexbeam_model_<first 12 hex digits>``, never as
``model``. A user's own ``model`` package, the project checkout, or a second FMU built
from other sources in the same process each keep their own code (every import inside
the package is relative, so it runs under any name).
"""
import importlib.util
import os
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

PREFIX = "flexbeam_model_"
SEED = "flexbeam_numba_cache.zip"  # in the resources: <folder in model>/<numba cache file>
FIXED_MTIME = 1_600_000_000  # the sources' mtime in every cached copy (2020-09-13)
_by_folder = {}  # resources/model folder -> its imported package (skips re-hashing)


def source_digest(package_dir):
    """model.compiled.source_digest, loaded from the file alone: the package itself
    must not be imported before it is in its final place."""
    spec = importlib.util.spec_from_file_location("flexbeam_compiled_digest",
                                                  Path(package_dir) / "compiled.py")
    compiled = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(compiled)
    return compiled.source_digest(package_dir)


def cache_root():
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "flexbeam"


def cached_model_dir(package_dir, digest=None, seed=None):
    """A folder holding a copy of ``package_dir`` (as ``model/``) that stays put, so that
    numba's cache next to it stays valid, seeded from the compiled cache in ``seed``
    (if any). Written atomically (copy to a temporary folder, then rename); a concurrent
    process that renamed first wins, and its copy is used."""
    final = cache_root() / f"model-{digest or source_digest(package_dir)}"
    if (final / "model" / "__init__.py").is_file():
        fix_mtimes(final / "model")  # a copy made before the mtimes were fixed
        return final
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name[:18]}-", dir=final.parent))
    try:
        shutil.copytree(package_dir, tmp / "model", copy_function=shutil.copy2,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        fix_mtimes(tmp / "model")
        if seed is not None and Path(seed).is_file():
            with zipfile.ZipFile(seed) as z:
                for name in z.namelist():  # <folder in model>/<file>
                    folder, _, file = name.rpartition("/")
                    target = tmp / "model" / folder / "__pycache__"
                    target.mkdir(exist_ok=True)
                    (target / file).write_bytes(z.read(name))
        try:
            os.rename(tmp, final)
        except OSError:
            if not (final / "model" / "__init__.py").is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return final


def fix_mtimes(folder):
    for path in Path(folder).rglob("*.py"):
        if path.stat().st_mtime != FIXED_MTIME:
            os.utime(path, (FIXED_MTIME, FIXED_MTIME))


def compiled_cache(folder):
    """(folder relative to the package, file) of the numba cache of a cached copy, if its
    sources carry the fixed mtimes (else its entries would not match elsewhere)."""
    folder = Path(folder)
    if any(p.stat().st_mtime != FIXED_MTIME for p in folder.rglob("*.py")):
        return []
    return [(p.parent.parent.relative_to(folder), p) for p in sorted(folder.rglob("__pycache__/*"))
            if p.suffix in (".nbi", ".nbc") or p.name == "sources.sha256"]


def import_model(resources):
    """The ``model`` package shipped in ``resources``, imported (once per process and
    source digest) from its cached copy, or from ``resources`` itself when no cache folder
    can be written (then numba compiles for every unpacked FMU)."""
    package = Path(resources) / "model"
    if package in _by_folder:
        return _by_folder[package]
    if not (package / "__init__.py").is_file():
        raise ImportError(f"{package} holds no model package: the FMU is incomplete")
    digest = source_digest(package)
    name = PREFIX + digest[:12]
    module = sys.modules.get(name)
    if module is None:
        try:
            folder = cached_model_dir(package, digest, Path(resources) / SEED) / "model"
        except OSError as exc:
            print(f"flexbeam FMU: cannot use the cache {cache_root()} ({exc}); the compiled "
                  f"kernels are rebuilt for every unpacked FMU", file=sys.stderr)
            folder = package
        module = import_package(name, folder)
    _by_folder[package] = module
    return module


def import_package(name, folder):
    """Import the package in ``folder`` as ``name`` (its submodules as ``name.x``)."""
    spec = importlib.util.spec_from_file_location(name, Path(folder) / "__init__.py",
                                                  submodule_search_locations=[str(folder)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        for key in [k for k in sys.modules if k == name or k.startswith(name + ".")]:
            del sys.modules[key]
        raise
    return module
