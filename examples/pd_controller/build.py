"""Build the PD-controller FMU: python examples/pd_controller/build.py [-o OUT.fmu]
(default build/PDController.fmu); checks it with fmpy.validation.validate_fmu."""
import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def build_pd_controller(out=None):
    from flexbeam_tools.cosim import build_python_fmu
    return build_python_fmu(HERE / "pd_controller.py",
                            out or HERE.parent.parent / "build" / "PDController.fmu")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("-o", "--output")
    print("built", build_pd_controller(parser.parse_args().output))
    sys.exit(0)
