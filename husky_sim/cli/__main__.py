"""`python -m husky_sim.cli`: the same as the `husky-sim` command."""

import sys

from husky_sim.cli import main

sys.exit(main())
