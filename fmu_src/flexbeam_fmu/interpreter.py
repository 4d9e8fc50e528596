"""The record of a Python interpreter the FMU's runtime can start in a host that runs
none (a C master): its shared library, home and package folders.

build_fmu.py writes it, for the interpreter that builds, to
resources/flexbeam_runtime.cfg; the runtime runs this file as a script (``--check``)
with another executable, $FLEXBEAM_PYTHON or a python3 on PATH, to get the same lines
for it. One ``key=value`` per line (``python.site`` may repeat); no quoting, paths as
they are. With ``--check`` the interpreter must also find the packages the FMU imports;
else it prints ``flexbeam.problem=<what is missing and the fix>`` and exits 3.
"""
import importlib.util
import site
import sys
import sysconfig
from pathlib import Path


def shared_library():
    """The interpreter's libpython (None if it is linked statically)."""
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    if not name or not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    for folder in (sysconfig.get_config_var("LIBDIR"), Path(sys.base_prefix) / "lib"):
        if folder and (Path(folder) / name).is_file():
            return str(Path(folder) / name)
    return None


def record_lines():
    library = shared_library()
    if library is None:
        raise SystemExit(f"{sys.executable}: this Python has no shared libpython "
                         f"(built without --enable-shared); a native host cannot load it")
    lines = [f"python.executable={sys.executable}",
             f"python.version={sys.version_info.major}.{sys.version_info.minor}",
             f"python.library={library}", f"python.home={sys.base_prefix}"]
    folders = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]
    folders += [p for p in site.getsitepackages() if p not in folders]
    lines += [f"python.site={p}" for p in dict.fromkeys(folders) if Path(p).is_dir()]
    return lines


#: what the FMU imports at run time (the model's kernels and the slave)
NEEDED = ("numpy", "scipy", "numba")


def missing():
    return [name for name in NEEDED if importlib.util.find_spec(name) is None]


def missing_problem():
    """What is missing and the fix: the pip line of the FMU's requirements.txt (its pinned
    versions: requirements.py, loaded by path beside this file), or without one the
    bare names."""
    here = Path(__file__).resolve().parent
    spec = importlib.util.spec_from_file_location("flexbeam_requirements", here / "requirements.py")
    requirements = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(requirements)
    return requirements.check_requirements(here.parent) or \
        (f"this Python lacks {', '.join(missing())}: "
         f"{sys.executable} -m pip install {' '.join(missing())}")


if __name__ == "__main__":
    if "--check" in sys.argv[1:] and missing():
        print(f"flexbeam.problem={missing_problem()}")
        raise SystemExit(3)
    try:
        print("\n".join(record_lines()))
    except SystemExit as exc:  # no shared libpython
        print(f"flexbeam.problem={exc}")
        raise SystemExit(3) from None
