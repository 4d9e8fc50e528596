"""The FMU records the Python packages it imports where it runs
(resources/requirements.txt), and fmu_src/flexbeam_fmu/requirements.py checks a Python
against them: one message naming what is missing or of a wrong version, with the pip
command that fixes it, importing nothing heavy. Before, an FMU in a Python without numba
said only "No module named 'numba'"."""
import importlib.metadata
import json
import re
import shlex
import subprocess
import sys
import textwrap
import zipfile

import pytest

import build_fmu
from support.fmu import fmu_path, unpacked

requirements = build_fmu.slave_module("requirements")  # as the build and the FMU load it
REQUIREMENTS_PY = build_fmu.SLAVE_PACKAGE / "requirements.py"


def resources_with(tmp_path, *lines):
    (tmp_path / requirements.FILE).write_text("\n".join(lines) + "\n")
    return tmp_path


def installed(name):
    return importlib.metadata.version(name)


def minor_of(name):
    return ".".join(installed(name).split(".")[:2])


# -- the record ----------------------------------------------------------------------------
def accepts(spec, version):
    _, clauses, _ = requirements.parse(f"pkg{spec}")
    return requirements.satisfies(requirements.release(version), clauses)


def test_the_fmu_records_numpy_scipy_and_numba_and_this_python_meets_them():
    with zipfile.ZipFile(fmu_path("two_link")) as z:
        text = z.read(f"resources/{requirements.FILE}").decode()
    parsed = [requirements.parse(line) for line in text.splitlines()]
    specs = {p[0]: p[2][len(p[0]):] for p in parsed if p is not None}
    assert set(specs) == {"numpy", "scipy", "numba"}
    minimums = build_fmu.supported_minimums()
    for name in ("numpy", "scipy"):  # the build's major release, from the project's minimum
        major = requirements.release(installed(name))[0]
        assert accepts(specs[name], installed(name)) and accepts(specs[name], f"{major}.999")
        assert not accepts(specs[name], f"{major + 1}.0")
        below = requirements.release(minimums[name])[:-1] + (requirements.release(minimums[name])[-1] - 1,)
        assert not accepts(specs[name], ".".join(map(str, below)))
    major, minor = requirements.release(installed("numba"))[:2]  # the build's major.minor
    for version, ok in ((installed("numba"), True), (f"{major}.{minor}.0", True),
                        (f"{major}.{minor}.99", True), (f"{major}.{minor + 1}.0", False),
                        (f"{major}.{minor - 1}.9", False)):
        assert accepts(specs["numba"], version) is ok, version
    for name in requirements.RUN_TIME:
        assert f"{name} {installed(name)}" in text  # the build's exact versions, as a comment
    _, folder = unpacked(fmu_path("two_link"))
    assert requirements.check_requirements(f"{folder}/resources") is None


@pytest.mark.parametrize("built, expected", [
    ({"numpy": "2.4.6", "scipy": "1.17.1", "numba": "0.68.1"},
     ["numpy>=2.0,<3", "scipy>=1.11,<2", "numba==0.68.*"]),
    ({"numpy": "1.26.4", "scipy": "1.11.4", "numba": "0.59.1"},
     ["numpy>=1.26,<2", "scipy>=1.11,<2", "numba==0.59.*"])])
def test_the_record_is_the_builds_major_release_from_the_minimum_and_numbas_minor(built,
                                                                                   expected):
    lines = requirements.requirement_lines({"numpy": "1.26", "scipy": "1.11", "numba": "0.59"},
                                           versions=built)
    assert [line for line in lines if not line.startswith("#")] == expected
    assert f"numpy {built['numpy']}, scipy {built['scipy']}, numba {built['numba']}." in lines[2]


RUN = textwrap.dedent("""
    import importlib.metadata, json, sys
    import fmpy
    allowed = set(json.loads(sys.argv[2]))
    owners = importlib.metadata.packages_distributions()
    # every module of an installed distribution that is not allowed: as if not installed
    blocked = {top for top, dists in owners.items() if not {d.lower() for d in dists} & allowed}
    refused = []

    class NotInstalled:
        def find_spec(self, name, path=None, target=None):
            if name.partition(".")[0] in blocked:
                refused.append(name)
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
            return None

    unzip = fmpy.extract(sys.argv[1])
    fmpy.read_model_description(unzip)  # FMPy's own lazy imports (lxml) before the block
    sys.meta_path.insert(0, NotInstalled())
    result = fmpy.simulate_fmu(unzip, stop_time=0.01)
    loaded = {m.partition(".")[0] for m in sys.modules}
    print(json.dumps({"refused": sorted(set(refused)), "final": float(result["energy.total"][-1]),
                      "loaded": sorted({d.lower() for m in loaded for d in owners.get(m, [])})}))
""")


def dependencies(names):
    """``names`` and every package they require (not their extras), transitively."""
    found, todo = set(), list(names)
    while todo:
        name = todo.pop().lower()
        if name in found:
            continue
        found.add(name)
        for line in importlib.metadata.requires(name) or []:
            if "extra ==" not in line:
                todo.append(re.match(r"[A-Za-z0-9_.-]+", line).group())
    return found


def test_the_fmu_runs_with_only_the_recorded_packages(tmp_path):
    """A Python in which, once FMPy (the host) is loaded, only the recorded packages, what
    they require and pythonfmu (it travels in the FMU) can be imported: the FMU runs.
    Optional imports of the packages (numba tries yaml) are refused and do no harm."""
    allowed = sorted(dependencies(requirements.RUN_TIME) | {"pythonfmu", "fmpy"})
    script = tmp_path / "run.py"
    script.write_text(RUN)
    r = subprocess.run([sys.executable, str(script), str(fmu_path("two_link")),
                        json.dumps(allowed)], capture_output=True, text=True, timeout=600,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.splitlines()[-1])
    print(f"refused imports: {out['refused']}")
    assert {"numpy", "scipy", "numba"} <= set(out["loaded"])
    assert out["final"] == pytest.approx(0.8357, abs=1e-3)  # two_link's energy, kept


# -- the check -------------------------------------------------------------------------------
def test_a_python_with_compatible_versions_passes(tmp_path):
    folder = resources_with(tmp_path, "# a comment", "",
                            f"numpy=={installed('numpy')}  # the exact version",
                            f"numba=={minor_of('numba')}.*", "scipy>=1.0,<99")
    assert requirements.check_requirements(folder) is None


def test_no_record_is_nothing_to_check(tmp_path):
    assert requirements.check_requirements(tmp_path) is None


def test_missing_and_incompatible_packages_make_one_message_with_the_pip_command(tmp_path):
    folder = resources_with(tmp_path, "numpy>=99", "scipy>=1.0", "flexbeam_no_such_package>=1.0",
                            f"numba!={minor_of('numba')}.*")
    message = requirements.check_requirements(folder)
    assert "\n" not in message
    assert f"numpy is {installed('numpy')}, this FMU needs numpy>=99" in message
    assert "flexbeam_no_such_package is missing" in message
    assert f"numba is {installed('numba')}, this FMU needs numba!={minor_of('numba')}.*" in message
    assert "scipy" not in message  # it is fine
    command = message.split("Fix: ", 1)[1]
    assert shlex.split(command) == [sys.executable, "-m", "pip", "install", "numpy>=99",
                                    "flexbeam_no_such_package>=1.0",
                                    f"numba!={minor_of('numba')}.*"]


CHILD = textwrap.dedent("""
    import importlib.util, json, sys
    sys.modules["numba"] = None  # an import of numba now fails, as where it is not installed
    spec = importlib.util.spec_from_file_location("requirements_check", sys.argv[1])
    check = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(check)
    message = check.check_requirements(sys.argv[2])
    heavy = sorted(m for m, module in sys.modules.items()
                   if module is not None and m.partition(".")[0] in ("numpy", "scipy", "numba"))
    print(json.dumps({"message": message, "loaded": heavy}))
""")


def test_without_numba_the_message_names_it_and_the_install_line_and_loads_nothing_heavy(tmp_path):
    """The FMU's own record, checked in a Python where numba cannot be imported: the
    message is the one the FMU gives, and the check itself loads no numpy."""
    _, folder = unpacked(fmu_path("two_link"))
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    r = subprocess.run([sys.executable, "-I", str(script), str(REQUIREMENTS_PY),
                        f"{folder}/resources"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["loaded"] == []  # numpy, scipy: located, not imported
    message = out["message"]
    assert message.startswith(f"this FMU needs Python packages that {sys.executable} does not "
                              f"have: numba is missing. Fix: "), message
    assert message.endswith(f" -m pip install 'numba=={minor_of('numba')}.*'"), message


@pytest.mark.parametrize("version, spec, expected", [
    ("2.1", ">=2.1.0", True), ("2.1.0", "==2.1", True), ("2.1.0rc1", ">=2.1", True),
    ("0.68.1", "==0.68.*", True), ("0.680.1", "==0.68.*", False), ("0.67.9", "==0.68.*", False),
    ("1.26.4", ">=2.0,<3", False), ("3.0", ">=2.0,<3", False), ("2.9.9", ">=2.0,<3", True),
    ("1.11", ">1.11", False), ("1.11.1", ">1.11", True), ("1.2", "<=1.2.0", True),
    ("1.2", "!=1.2", False), ("0.69.0", "!=0.68.*", True)])
def test_versions_compare_by_their_numeric_release(version, spec, expected):
    assert accepts(spec, version) is expected


@pytest.mark.parametrize("line, fragment", [("numpy~=2.0", "cannot read '~=2.0'"),
                                            ("numba>=0.68.*", ".* goes with == or != only"),
                                            ("-r other.txt", "is not a requirement")])
def test_a_line_it_cannot_read_is_an_error_naming_it(line, fragment):
    with pytest.raises(ValueError, match=re.escape(fragment)):
        requirements.parse(line)
