"""``python -m vane_dem`` is ``vane-dem``."""

import sys

from .cli import main

sys.exit(main())
