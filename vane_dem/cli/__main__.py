"""``python -m vane_dem.cli`` is ``vane-dem``."""

import sys

from . import main

sys.exit(main())
