"""``python run_fmu.py [FMU] ...``: the ``flexbeam-run`` command (flexbeam_tools/run_fmu.py),
from a checkout. ``python run_fmu.py --help`` lists the options."""
import sys

from flexbeam_tools.run_fmu import main

if __name__ == "__main__":
    sys.exit(main())
