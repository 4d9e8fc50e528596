"""Build the PD-controller FMU: python examples/pd_controller/build.py [-o OUT.fmu]
(default build/PDController.fmu); checks it with fmpy.validation.validate_fmu."""
import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def build_pd_controller(out=None):
    from fmpy.validation import validate_fmu
    from pythonfmu.builder import FmuBuilder

    out = Path(out) if out else HERE.parent.parent / "build" / "PDController.fmu"
    out.parent.mkdir(parents=True, exist_ok=True)
    path = Path(FmuBuilder.build_FMU(HERE / "pd_controller.py", dest=out))
    problems = [str(p) for p in validate_fmu(str(path))]
    if problems:
        path.unlink()
        raise RuntimeError(f"{path} failed validation:\n  " + "\n  ".join(problems))
    return path


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("-o", "--output")
    print("built", build_pd_controller(parser.parse_args().output))
    sys.exit(0)
