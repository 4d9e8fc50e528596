"""The benchmarks' native programs, compiled at benchmark time with the C compiler $CC
(default cc):

- the FMPy floor (benchmarks/native/floor_fmu.c): a native FMI 2.0 co-simulation FMU
  with a given number of Real outputs that does no work, compiled against FMPy's FMI
  headers (fmpy/c-code), given its modelDescription.xml, zipped and checked with
  ``fmpy.validation.validate_fmu``;
- the C host (benchmarks/native/step_timer.c), which times doStep + getReal of an FMU
  with clock_gettime, and :func:`c_host_step` to run it.
"""
import hashlib
import os
import subprocess
import uuid
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

NATIVE = Path(__file__).resolve().parent / "native"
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
  generationTool="flexbeam benchmarks (benchmarks/native_fmus.py)" variableNamingConvention="flat"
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
    import fmpy
    from fmpy.validation import validate_fmu
    workdir = Path(workdir)
    fmu = workdir / f"{FLOOR_ID}_{n_outputs}.fmu"
    if fmu.exists():
        return fmu
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"flexbeam-floor-{n_outputs}")) + "}"
    binary = workdir / f"{FLOOR_ID}_{n_outputs}.so"
    _compile(["-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall", "-Werror",
              f"-I{Path(fmpy.__file__).parent / 'c-code'}", f"-DN_OUTPUTS={n_outputs}",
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


def build_step_timer(workdir):
    exe = Path(workdir) / "step_timer"
    if not exe.exists():
        _compile(["-O2", "-Wall", "-Werror", "-o", exe, NATIVE / "step_timer.c", "-ldl"],
                 "the C host")
    return exe


def c_host_step(workdir, fmu, steps, h, repeats):
    """(CPU, wall) seconds per doStep + getReal(all Real outputs) of ``fmu`` in the C
    host, best of ``repeats`` runs of ``steps`` steps of ``h`` from t = 0."""
    import fmpy
    exe = build_step_timer(workdir)
    md = fmpy.read_model_description(str(fmu))
    digest = hashlib.sha1(str(Path(fmu).resolve()).encode()).hexdigest()[:8]
    unzip = Path(workdir) / f"unzipped_{Path(fmu).stem}_{digest}"
    if not unzip.exists():
        with zipfile.ZipFile(fmu) as z:
            z.extractall(unzip)
    outputs = [str(v.valueReference) for v in md.modelVariables if v.causality == "output"]
    r = subprocess.run([str(exe), str(unzip), md.coSimulation.modelIdentifier, md.guid,
                        str(steps), repr(h), str(repeats), *outputs],
                       capture_output=True, text=True, timeout=1800)
    best = [line.split() for line in r.stdout.splitlines() if line.startswith("best ")]
    if r.returncode != 0 or not best:
        raise RuntimeError(f"the C host failed on {fmu} (exit {r.returncode}):\n"
                           f"{r.stdout[-1500:]}\n{r.stderr[-1500:]}")
    return float(best[0][2]) * 1e-6, float(best[0][4]) * 1e-6
