"""`python -m qpicar_ros.cli ...`: the `qpicar` command, for scripts and tests that run it as a module."""
import sys

from qpicar_ros.cli.main import main

sys.exit(main())
