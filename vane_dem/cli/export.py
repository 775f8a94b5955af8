"""``vane-dem export RUN.h5 --out RUN.csv``: a DEM record as a rheometer-style table (see :mod:`vane_dem.export`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import export, storage
from ..errors import InputError


def _export(args: argparse.Namespace) -> int:
    out, run = Path(args.out), Path(args.run)
    if out.exists() and run.exists() and out.resolve() == run.resolve():
        raise InputError("--out", args.out, "is the record itself: the table goes to another file")
    if out.exists() and not args.overwrite:
        raise InputError("--out", args.out, "exists; pass --overwrite to replace it")
    try:
        storage.check_writable(args.out)
    except OSError as exc:
        raise InputError("--out", args.out, f"cannot write the table there ({exc})") from None
    path = export.export_record(args.run, args.out)
    sys.stdout.write(f"table written to {path}\n")
    return 0


def register(subparsers) -> None:
    """Add ``export`` to the ``vane-dem`` parser."""
    p = subparsers.add_parser("export", help="write a DEM record as a rheometer-style CSV table")
    p.add_argument("run", metavar="RUN.h5", help="DEM record (vane-dem run, or a study's runs/*.h5)")
    p.add_argument("--out", required=True, metavar="RUN.csv", help="CSV file to write (not the record itself)")
    p.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    p.set_defaults(func=_export)
