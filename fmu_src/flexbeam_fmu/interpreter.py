"""The record of a Python interpreter the FMU's runtime can start in a host that runs
none (a C master): its shared library, home and package folders.

build_fmu.py writes it, for the interpreter that builds, to
resources/flexbeam_runtime.cfg; the runtime runs this file as a script with the
executable named by $FLEXBEAM_PYTHON to get the same lines for another interpreter.
One ``key=value`` per line (``python.site`` may repeat); no quoting, paths as they are.
"""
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


if __name__ == "__main__":
    print("\n".join(record_lines()))
