"""What every command writes on stdout: its machine form under ``--json``.

The human forms are each command's own (a line or a short table with
units); the JSON form is written here, the same way for every command.
"""

from __future__ import annotations

import sys
from typing import Any

from .. import storage
from ..provenance import json_safe


def emit_json(payload: Any) -> None:
    """Write ``payload`` to stdout as JSON (non-finite numbers as the strings summary.json uses)."""
    sys.stdout.write(storage.to_json(json_safe(payload)) + "\n")
