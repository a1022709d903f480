"""``python -m elsync`` is the ``elsync`` command line."""

import sys

from .cli import main

sys.exit(main())
