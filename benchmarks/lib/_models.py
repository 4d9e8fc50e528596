"""The models the benchmarks measure: the paper's example (two_link) in the paper's
and in the default discretisation, steps placed relative to the stability limit,
the compiled loops warmed up before any timing, and the two_link FMU, of this
checkout and of an older revision (``--baseline REV``)."""
import io
import subprocess
import tarfile
from pathlib import Path

import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
import model
from _setup import PYTHON, ROOT
from model.run.integrators import METHODS
from model.run.stability import step_limit

SCENE = ROOT / "scenes" / "two_link.toml"
#: the paper's discretisation and the project's default one (overrides of the scene)
DISCRETISATIONS = {
    "paper": {"bending": "paper", "mass_matrix": "consistent", "axial": "chord"},
    "default": {},  # five_point, hermite, stretch
}
TIP = ("beam2.tip.x", "beam2.tip.y")


def load(elements=None, disc="default", scene=SCENE, **overrides):
    """The assembled model of ``scene`` (default two_link) with ``elements`` per beam
    and discretisation ``disc``, plus any other overrides by parameter name."""
    ov = dict(DISCRETISATIONS[disc])
    if elements is not None:
        beams = model.load_scene(scene).beams
        ov.update({f"{b}.elements": elements for b in beams})
    ov.update(overrides)
    return model.assemble(model.load_scene(scene, overrides=ov))


def limit(m, method="rk4"):
    """Largest stable fixed step of an explicit ``method`` for model ``m`` at its
    initial state (the package's own estimate: omega_max and the method's bound)."""
    sim = model.Simulation(m)
    return step_limit(m, METHODS[method], sim.work, sim.state)


def warm_up(discretisations=DISCRETISATIONS, methods=METHODS):
    """Compile (or load from the cache) every method's loop for each discretisation,
    so that no timing includes it."""
    for disc in discretisations:
        for method in methods:
            model.simulate(load(4, disc), 2e-3, method, 1e-4, 1e-3)


def two_link_fmu(workdir, given=None):
    """The two_link FMU: ``given`` if not None, else built (once) into workdir."""
    if given is not None:
        return Path(given)
    fmu = Path(workdir) / "two_link.fmu"
    if not fmu.exists():
        subprocess.run([PYTHON, str(ROOT / "build_fmu.py"), str(SCENE), "-o", str(fmu)],
                       check=True, capture_output=True, text=True)
    return fmu


def baseline_tree(rev, workdir):
    """(commit, folder): the sources of git revision ``rev`` of this checkout, exported
    (git archive) into a folder of workdir."""
    found = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", "--quiet",
                            f"{rev}^{{commit}}"], capture_output=True, text=True)
    if found.returncode != 0:
        raise ValueError(f"--baseline {rev}: not a commit of {ROOT}. Fix: give a revision "
                         f"that `git rev-parse` knows (a hash, a branch, HEAD~3)")
    commit = found.stdout.strip()
    tree = Path(workdir) / f"baseline_{commit[:10]}"
    if not tree.exists():
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", commit],
                                 capture_output=True, check=True).stdout
        with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
            tar.extractall(tree, filter="data")
    return commit, tree


def baseline_fmu(rev, workdir):
    """The two_link FMU built by revision ``rev``'s own build_fmu.py from its own sources
    (in a folder of workdir, once), for timing beside this checkout's in one run."""
    commit, tree = baseline_tree(rev, workdir)
    fmu = tree / "build" / "two_link.fmu"
    if not fmu.exists():
        built = subprocess.run([PYTHON, str(tree / "build_fmu.py"),
                                str(tree / "scenes" / "two_link.toml"), "-o", str(fmu)],
                               cwd=tree, capture_output=True, text=True)
        if built.returncode != 0 or not fmu.exists():
            raise RuntimeError(f"--baseline {rev} ({commit[:10]}): its build_fmu.py failed "
                               f"(exit {built.returncode}):\n{built.stdout[-1500:]}"
                               f"{built.stderr[-1500:]}")
    return fmu
