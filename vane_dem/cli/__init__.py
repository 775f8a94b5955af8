"""Command-line entry point ``vane-dem``.

Exit codes (signac-style, plain): 0 success, 1 a run failed, 2 input refused
before any work started; 130 after Ctrl-C, 143 after SIGTERM and 129 after
SIGHUP (each handled as Ctrl-C: :mod:`vane_dem.signals`).  Sub-commands live in small modules, each with a
``register(subparsers)`` function:

* :mod:`vane_dem.cli.theory` -- ``vane-dem theory predict|steady|simulate``
* :mod:`vane_dem.cli.dem` -- ``vane-dem scene show``, ``prepare``, ``run``
* :mod:`vane_dem.cli.study` -- ``vane-dem study``, ``demo``
* :mod:`vane_dem.cli.export` -- ``vane-dem export`` (a record as a rheometer table)
"""

from __future__ import annotations

import argparse
import sys

from ..errors import EXIT_BAD_INPUT, VaneDemError
from .. import provenance, signals
from ..scene import parse_override
from . import dem, export, study, theory

_COMMAND_MODULES = (theory, dem, study, export)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit code 2."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def _version_text(own: str) -> str:
    # from the installed distributions: reading them starts neither LAMMPS nor MPI
    vers = provenance.versions()
    return f"vane_dem {own} (LAMMPS {vers['lammps'] or 'not installed'}, MPICH {vers['mpich'] or 'not installed'})"


def build_parser() -> argparse.ArgumentParser:
    """Build the full ``vane-dem`` parser from the command modules."""
    from .. import __version__

    parser = _Parser(prog="vane-dem", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=_version_text(__version__))
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for module in _COMMAND_MODULES:
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``vane-dem`` and return its exit code."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    signals.install()
    try:
        provenance.note_invocation(argv, dict(parse_override(s) for s in (getattr(args, "set", None) or [])))
        return int(args.func(args) or 0)
    except VaneDemError as exc:
        sys.stderr.write(f"vane-dem: error: {exc}\n")
        return exc.exit_code
    except KeyboardInterrupt as exc:
        how = f" by {exc.args[0].split()[-1]}" if isinstance(exc, signals.Interrupted) else ""
        sys.stderr.write(f"vane-dem: interrupted{how}; what was recorded so far is on disk (--resume continues a run)\n")
        return exc.exit_code if isinstance(exc, signals.Interrupted) else 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
