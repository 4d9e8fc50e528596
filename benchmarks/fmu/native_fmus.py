"""The benchmarks' native programs, compiled at benchmark time with the C compiler $CC
(default cc):

- the FMPy floor (benchmarks/fmu/native/floor_fmu.c): a native FMI 2.0 co-simulation FMU
  with a given number of Real outputs that does no work, compiled against FMPy's FMI
  headers (fmpy/c-code), given its modelDescription.xml, zipped and checked with
  ``fmpy.validation.validate_fmu``;
- the C hosts, which time an FMU's calls with clock_gettime: step_timer.c (doStep +
  getReal, run by :func:`c_host_step`) and derivative_timer.c (Model Exchange:
  SetTime + SetContinuousStates + GetDerivatives, run by :func:`c_host_derivatives`).
"""
import hashlib
import os
import subprocess
import uuid
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import fmpy

NATIVE = Path(__file__).resolve().parent / "native"
FMI_HEADERS = f"-I{Path(fmpy.__file__).parent / 'c-code'}"  # FMPy's copy of the FMI headers
FLOOR_ID = "flexbeam_floor"


class NativeBuildError(RuntimeError):
    pass


def _compile(arguments, what):
    command = [os.environ.get("CC", "cc"), *map(str, arguments)]
    try:
        subprocess.run(command, check=True, capture_output=True, text=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        raise NativeBuildError(f"cannot compile {what} ({' '.join(command)}): "
                               f"{(getattr(exc, 'stderr', '') or str(exc)).strip()}. Fix: install "
                               f"a C compiler, or name one in $CC") from exc


def floor_description(n_outputs, guid):
    outputs = "\n".join(
        f'    <ScalarVariable name="y{i + 1}" valueReference="{i}" causality="output" '
        f'variability="continuous" description="the time reached"><Real unit="s"/></ScalarVariable>'
        for i in range(n_outputs))
    unknowns = "\n".join(f'      <Unknown index="{i + 1}" dependencies=""/>' for i in range(n_outputs))
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{FLOOR_ID}" guid={quoteattr(guid)}
  description="A co-simulation FMU that does no work: the floor of a master's cost per step"
  generationTool="flexbeam benchmarks (benchmarks/fmu/native_fmus.py)" variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{FLOOR_ID}" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false"/>
  <UnitDefinitions><Unit name="s"><BaseUnit s="1"/></Unit></UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.001"/>
  <ModelVariables>
{outputs}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns}
    </Outputs>
    <InitialUnknowns>
{unknowns}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def build_floor(workdir, n_outputs):
    """The floor FMU with ``n_outputs`` Real outputs, built in ``workdir``; its path."""
    from fmpy.validation import validate_fmu
    workdir = Path(workdir)
    fmu = workdir / f"{FLOOR_ID}_{n_outputs}.fmu"
    if fmu.exists():
        return fmu
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"flexbeam-floor-{n_outputs}")) + "}"
    binary = workdir / f"{FLOOR_ID}_{n_outputs}.so"
    _compile(["-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall", "-Werror",
              FMI_HEADERS, f"-DN_OUTPUTS={n_outputs}",
              f'-DFLOOR_GUID="{guid}"', "-o", binary, NATIVE / "floor_fmu.c"], "the floor FMU")
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", floor_description(n_outputs, guid))
        z.write(binary, f"binaries/linux64/{FLOOR_ID}.so")
        z.write(NATIVE / "floor_fmu.c", "sources/floor_fmu.c")
    problems = validate_fmu(str(fmu))
    if problems:
        fmu.unlink()
        raise NativeBuildError("the floor FMU fails validate_fmu:\n  " + "\n  ".join(problems))
    return fmu


def build_host(workdir, program):
    """benchmarks/fmu/native/<program>.c compiled into ``workdir`` (once): the executable."""
    exe = Path(workdir) / program
    if not exe.exists():
        _compile(["-O2", "-Wall", "-Werror", FMI_HEADERS, "-o", exe, NATIVE / f"{program}.c",
                  "-ldl"], f"the C host {program}")
    return exe


def _run_host(workdir, program, fmu, *arguments):
    """The fields of the ``best`` line that C host ``program`` prints for ``fmu``
    (unpacked once into ``workdir``), run with the FMU's identifier, GUID and
    ``arguments``."""
    exe = build_host(workdir, program)
    md = fmpy.read_model_description(str(fmu))
    digest = hashlib.sha1(str(Path(fmu).resolve()).encode()).hexdigest()[:8]
    unzip = Path(workdir) / f"unzipped_{Path(fmu).stem}_{digest}"
    if not unzip.exists():
        with zipfile.ZipFile(fmu) as z:
            z.extractall(unzip)
    identifier = (md.coSimulation or md.modelExchange).modelIdentifier
    r = subprocess.run([str(exe), str(unzip), identifier, md.guid, *map(str, arguments)],
                       capture_output=True, text=True, timeout=1800)
    best = [line.split() for line in r.stdout.splitlines() if line.startswith("best ")]
    if r.returncode != 0 or not best:
        raise RuntimeError(f"the C host {program} failed on {fmu} (exit {r.returncode}):\n"
                           f"{r.stdout[-1500:]}\n{r.stderr[-1500:]}")
    return best[0]


def c_host_step(workdir, fmu, steps, h, repeats):
    """(CPU, wall) seconds per doStep + getReal(all Real outputs) of ``fmu`` in the C
    host step_timer, best of ``repeats`` runs of ``steps`` steps of ``h`` from t = 0."""
    md = fmpy.read_model_description(str(fmu))
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    best = _run_host(workdir, "step_timer", fmu, steps, repr(h), repeats, *outputs)
    return float(best[2]) * 1e-6, float(best[4]) * 1e-6


def c_host_derivatives(workdir, fmu, calls, repeats):
    """CPU seconds per fmi2SetTime + fmi2SetContinuousStates + fmi2GetDerivatives of
    ``fmu``'s Model Exchange interface in the C host derivative_timer, best of
    ``repeats`` runs of ``calls`` calls."""
    md = fmpy.read_model_description(str(fmu))
    best = _run_host(workdir, "derivative_timer", fmu, md.numberOfContinuousStates, calls,
                     repeats)
    return float(best[2]) * 1e-6
