"""`python -m tmpdsl` runs the tmpc command line."""

import sys

from tmpdsl.cli import main

sys.exit(main())
