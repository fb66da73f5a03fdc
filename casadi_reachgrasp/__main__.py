"""``python -m casadi_reachgrasp``: the ``reachgrasp`` command."""

import sys

from .apps.cli import main

sys.exit(main())
