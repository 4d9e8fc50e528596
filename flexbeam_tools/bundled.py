"""What the project ships beside its code: the scenes (``scenes/``) and the FMU's sources
(``fmu_src/``: the slave package, pythonfmu's entry script, the C runtime).

In a checkout (and an editable install of it) they are the checkout's folders; an
installed wheel carries them as package data of this package (pyproject.toml's
package-dir: ``flexbeam_tools/scenes``, ``flexbeam_tools/fmu_src``), so that
``flexbeam-build two_link`` works from any folder. Every command takes a bundled scene
by its name (``two_link``) where it takes a scene file.
"""
import tomllib
from pathlib import Path

from model import SceneError

CHECKOUT = Path(__file__).resolve().parent.parent


def folder(name):
    """The folder ``name`` (``scenes`` or ``fmu_src``): the checkout's, else the
    installed package's copy."""
    here = CHECKOUT / name
    if (CHECKOUT / "pyproject.toml").is_file() and here.is_dir():
        return here
    return Path(__file__).resolve().parent / name


def scenes():
    """{name: (path, description)} of the bundled scenes, by name."""
    found = {}
    for path in sorted(folder("scenes").glob("*.toml")):
        with open(path, "rb") as f:
            description = tomllib.load(f).get("description", "")
        found[path.stem] = (path, description)
    return found


def scene_file(text):
    """The scene file ``text`` names: a path as given if it is one (it exists, ends in
    .toml or has a folder), else the bundled scene of that name; a SceneError naming the
    bundled scenes if it is neither."""
    path = Path(text)
    if path.exists() or path.suffix == ".toml" or len(path.parts) > 1:
        return path
    bundled = scenes()
    if text in bundled:
        return bundled[text][0]
    raise SceneError(f"{text}: no such scene file, and no bundled scene of that name. Fix: "
                     f"give the path of a .toml scene file, or one of the bundled scenes "
                     f"({', '.join(bundled)}; flexbeam scenes lists them).")
