"""``python -m safeqp_cli.cli``: the command line as a module."""

import sys

from . import main

sys.exit(main())
