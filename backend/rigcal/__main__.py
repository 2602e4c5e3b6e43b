"""`python -m rigcal` runs the CLI."""

import sys

from rigcal.cli import main

sys.exit(main())
