"""``python -m derive`` runs the elsync command line."""

import sys

from .cli import main

sys.exit(main())
