"""``python -m skillweave``: the same command line as the ``skillweave`` script."""

import sys

from skillweave.cli import main

sys.exit(main())
