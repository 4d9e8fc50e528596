from flexbeam_tools.cli import main

raise SystemExit(main(prog="python -m model"))
