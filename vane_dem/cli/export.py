"""``vane-dem export RUN.h5 --out RUN.csv``: a DEM record as a rheometer-style table (see :mod:`vane_dem.export`)."""

from __future__ import annotations

import argparse
import sys

from .. import export, storage
from ..errors import InputError


def _export(args: argparse.Namespace) -> int:
    try:
        storage.check_writable(args.out)
    except OSError as exc:
        raise InputError("--out", args.out, f"cannot write the table there ({exc})") from None
    path = export.export_record(args.run, args.out)
    sys.stderr.write(f"vane-dem: table written to {path}\n")
    return 0


def register(subparsers) -> None:
    """Add ``export`` to the ``vane-dem`` parser."""
    p = subparsers.add_parser("export", help="write a DEM record as a rheometer-style CSV table")
    p.add_argument("run", metavar="RUN.h5", help="DEM record (vane-dem run, or a study's runs/*.h5)")
    p.add_argument("--out", required=True, metavar="RUN.csv", help="CSV file to write")
    p.set_defaults(func=_export)
