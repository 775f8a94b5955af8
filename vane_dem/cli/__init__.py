"""Command-line entry point ``vane-dem``.

Every command follows one convention (signac-style): stdout carries a short
human result with units, ``--json`` the machine form of it, stderr the
progress and the messages; a closed pipe (``vane-dem scene show tiny | head``)
ends quietly.  Exit codes: 0 success, 1 a run failed, 2 input refused before
any work started (bare ``vane-dem`` too, after the usage); 130 after Ctrl-C,
143 after SIGTERM and 129 after SIGHUP (each handled as Ctrl-C:
:mod:`vane_dem.signals`).  Sub-commands live in small modules, each with a
``register(subparsers)`` function:

* :mod:`vane_dem.cli.theory` -- ``vane-dem theory predict|steady|simulate``
* :mod:`vane_dem.cli.dem` -- ``vane-dem scene show``, ``prepare``, ``run``
* :mod:`vane_dem.cli.study` -- ``vane-dem study``, ``demo``
* :mod:`vane_dem.cli.export` -- ``vane-dem export`` (a record as a rheometer table)
"""

from __future__ import annotations

import argparse
import os
import re
import sys

from ..errors import EXIT_BAD_INPUT, VaneDemError
from .. import provenance, signals
from ..scene import parse_override
from . import dem, export, study, theory

_COMMAND_MODULES = (theory, dem, study, export)

#: the LAMMPS releases the tests have run on; pyproject.toml pins ``lammps[mpi]`` to the same range
#: (tests/test_packaging.py holds the two together), and ``vane-dem --version`` warns outside it
LAMMPS_TESTED = (">=", "2025.7.22"), ("<", "2025.8")

DESCRIPTION = """The granular vane rheometer emulator: DEM in LAMMPS and the fluidity model of the
secular-drift scenario (Pons et al., arXiv:1412.3288).

SCENE is a bundled name ({scenes}) or a TOML file.
Start with `vane-dem demo`, the letter's measurement on a small scene (a few
minutes), or `vane-dem COMMAND --help`."""

EPILOG = """stdout holds a short result with units (--json: the machine form), stderr the progress.
Exit codes: 0 success, 1 a run failed, 2 input refused before any work."""


def _version_tuple(text: str) -> tuple[int, ...]:
    """``"2025.7.22.4.0"`` -> ``(2025, 7, 22, 4, 0)``: the leading numeric parts of a version."""
    parts = []
    for piece in text.split("."):
        m = re.match(r"\d+", piece)
        if not m:
            break
        parts.append(int(m.group()))
    return tuple(parts)


def lammps_in_tested_range(version: str) -> bool:
    """Whether a LAMMPS ``version`` lies in :data:`LAMMPS_TESTED` (both bounds compared part by part)."""
    v = _version_tuple(version)
    for op, bound in LAMMPS_TESTED:
        b = _version_tuple(bound)
        if (op == ">=" and not v >= b) or (op == "<" and not v[:len(b)] < b):
            return False
    return True


def lammps_warning(version: str | None) -> str | None:
    """The line ``--version`` adds for a LAMMPS outside the tested range, or None where it is inside."""
    if version is None or lammps_in_tested_range(version):
        return None
    tested = ",".join(op + b for op, b in LAMMPS_TESTED)
    return (f"warning: LAMMPS {version} is outside the tested range {tested}: it may prepare other packings "
            "and change the pair/local behaviour vane_dem works around")


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit code 2."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


class _Version(argparse.Action):
    """``--version``: vane_dem's, LAMMPS's and MPICH's versions on stdout; a LAMMPS outside the tested range warned of."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="print the versions of vane_dem, LAMMPS and MPICH and exit (with a warning on stderr "
                              "for a LAMMPS outside the tested range)")

    def __call__(self, parser, namespace, values, option_string=None):
        from .. import __version__

        # from the installed distributions: reading them starts neither LAMMPS nor MPI
        vers = provenance.versions()
        sys.stdout.write(f"vane_dem {__version__} (LAMMPS {vers['lammps'] or 'not installed'}, "
                         f"MPICH {vers['mpich'] or 'not installed'})\n")
        warning = lammps_warning(vers["lammps"])
        if warning:
            sys.stderr.write(f"vane-dem: {warning}\n")
        parser.exit(0)


def build_parser() -> argparse.ArgumentParser:
    """Build the full ``vane-dem`` parser from the command modules."""
    from ..scene import BUNDLED

    parser = _Parser(prog="vane-dem", description=DESCRIPTION.format(scenes=", ".join(BUNDLED)), epilog=EPILOG,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser, title="commands")
    for module in _COMMAND_MODULES:
        module.register(sub)
    return parser


def _quiet_pipe() -> None:
    """After stdout's reader has gone (``| head``): point stdout at /dev/null, so that the flush at exit is silent."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass  # stdout is no file descriptor (a test's capture): nothing will flush into a closed pipe


def main(argv: list[str] | None = None) -> int:
    """Run ``vane-dem`` and return its exit code."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        # no command: what there is to do, rather than argparse's bare "required" line
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    signals.install()
    try:
        provenance.note_invocation(argv, dict(parse_override(s) for s in (getattr(args, "set", None) or [])))
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # here, where a closed pipe is caught, not at the interpreter's exit
        return code
    except BrokenPipeError:
        _quiet_pipe()
        return 0
    except VaneDemError as exc:
        sys.stderr.write(f"vane-dem: error: {exc}\n")
        return exc.exit_code
    except KeyboardInterrupt as exc:
        how = f" by {exc.args[0].split()[-1]}" if isinstance(exc, signals.Interrupted) else ""
        sys.stderr.write(f"vane-dem: interrupted{how}; what was recorded so far is on disk (--resume continues a run)\n")
        return exc.exit_code if isinstance(exc, signals.Interrupted) else 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
