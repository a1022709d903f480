"""``python -m runtime`` (in a checkout): an alias of the ``elsync`` command line."""

import sys

from elsync.cli import main

sys.exit(main())
