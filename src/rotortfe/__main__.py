"""``python -m rotortfe``: the same command line as the ``rotortfe`` console script."""

import sys

from .cli import main

sys.exit(main())
