"""`python -m alma` runs the `alma` command line."""

import sys

from alma.cli import main

sys.exit(main())
