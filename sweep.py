"""``python sweep.py FMU --param NAME=SPEC ...``: the ``flexbeam-sweep`` command
(flexbeam_tools/sweep/cli.py), from a checkout. ``python sweep.py --help`` lists the options."""
import sys

from flexbeam_tools.sweep.cli import main

if __name__ == "__main__":
    sys.exit(main())
