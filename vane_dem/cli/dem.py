"""``vane-dem scene show | prepare | run``: the DEM vane rheometer from the shell.

SCENE is a TOML file or a bundled name (``default``, ``tiny``).  ``--set
section.field=value`` (repeatable, TOML syntax for the value, e.g.
``--set grains.count=0``, ``--set cell.R='"9 d"'`` or ``--set cell.R=9d``)
overrides the scene on every command.  Input is validated before LAMMPS
starts; a refusal is one line and exit code 2.

Checkpoints: a run writes ``RUN.h5.ckpt/`` every
``numerics.checkpoint_interval`` of simulated time; after a crash or a kill,
``vane-dem run SCENE --out RUN.h5 --resume`` (same scene, same ``--set``)
continues from the last one and gives the same series as an uninterrupted
run (see :mod:`vane_dem.dem.checkpoint`).  A run made with
``--keep-checkpoint`` can later be extended: ``--resume`` with a longer
``--set protocol.modulation_time=...`` continues it from its last sample.

LAMMPS writes no log unless ``--lammps-log PATH`` asks for one (``run``,
``prepare``); the log changes nothing in the run.

``run`` refuses a run estimated to cost more than ``--max-core-hours``
(default 24; :func:`vane_dem.scene.check_run_cost`), and ``run`` and
``prepare`` refuse a ``study.*`` override, which only ``vane-dem study``
reads.

Several cores: ``mpiexec -n 2 vane-dem run SCENE --out run.h5`` with the
``mpiexec`` of the venv (MPICH from ``lammps[mpi]``); rank 0 writes.
"""

from __future__ import annotations

import argparse
import sys

from .. import scene as scene_mod
from .. import storage
from ..errors import InputError
from ..provenance import json_safe


def _load(args: argparse.Namespace, *, study_ok: bool = True) -> scene_mod.Scene:
    # bare words that are not TOML (e.g. 9d) arrive as strings, as lengths in d want
    overrides = dict(scene_mod.parse_override(s) for s in (args.set or []))
    if not study_ok:
        for key, value in overrides.items():
            if key.split(".")[0] == "study":
                # the scene ignores its [study] table: taken silently, the override would change nothing
                raise InputError(key, value, f"a [study] field does nothing in `vane-dem {args.command}`, which "
                                             f"runs the scene alone; give it to `vane-dem study`")
    return scene_mod.load_scene(args.scene, overrides)


def _add_scene_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", metavar="SCENE", help="scene TOML file or bundled name (default, tiny)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scene field (repeatable)")


def _add_log_arg(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--lammps-log", default=None, metavar="PATH", help=f"keep LAMMPS's log of {what} in PATH")


def grain_count(sc: scene_mod.Scene) -> tuple[int | None, str]:
    """The grains a run of ``sc`` simulates (after the vane's placement), or None if not known yet; and whence.

    The vane deletes the grains it overlaps when it is placed, so the count
    is the prepared packing's (``n_grains`` of its statistics), read from the
    cache; no LAMMPS runs here.
    """
    if sc.n_grains_inserted == 0:
        return 0, "no grains"
    from .. import dem

    pk = dem.cached_packing(sc)
    if pk is None:
        return None, (f"known after `vane-dem prepare` of this scene (the vane deletes the grains it overlaps "
                      f"among the {sc.n_grains_inserted} inserted)")
    return int(pk.stats["n_grains"]), f"after vane placement, from the cached packing {pk.key}"


def _show(args: argparse.Namespace) -> int:
    sc = _load(args)
    n, note = grain_count(sc)
    der = {}
    for k, v in scene_mod.derive(sc).as_dict().items():
        der[k] = v
        if k == "n_grains_inserted":  # the two counts side by side
            der.update(n_grains=n, n_grains_note=note)
    if args.json:
        out = dict(sc.to_dict())
        out.update(der)
        out["derived"] = der
        sys.stdout.write(storage.to_json(json_safe(out)) + "\n")
        return 0
    for name, sec in sc.to_dict().items():
        if isinstance(sec, dict):
            sys.stdout.write(f"[{name}]\n")
            for k, v in sec.items():
                sys.stdout.write(f"  {k} = {v}\n")
        else:
            sys.stdout.write(f"{name} = {sec}\n")
    sys.stdout.write("[derived]\n")
    for k, v in der.items():
        if k == "n_grains_note":
            continue
        if k == "n_grains":
            sys.stdout.write(f"  n_grains = {'unknown' if v is None else v}  # {note}\n")
        else:
            sys.stdout.write(f"  {k} = {v:.6g}\n" if isinstance(v, float) else f"  {k} = {v}\n")
    return 0


def _prepare(args: argparse.Namespace) -> int:
    sc = _load(args, study_ok=False)
    from .. import dem

    cached = not args.force and dem.cached_packing(sc) is not None
    pk = dem.prepare(sc, progress=not args.quiet, force=args.force, lammps_log=args.lammps_log)
    if dem.mpi_rank() == 0:
        if cached and args.lammps_log:
            sys.stderr.write(f"vane-dem: the packing is cached, LAMMPS did not run: no log written to "
                             f"{args.lammps_log} (--force prepares again)\n")
        sys.stdout.write(storage.to_json({"key": pk.key, "data_file": str(pk.data_file), **pk.stats}) + "\n")
    return 0


def _run(args: argparse.Namespace) -> int:
    sc = _load(args, study_ok=False)
    # before the output is looked at or a packing prepared: a run nobody can afford is refused first
    scene_mod.check_run_cost(sc, args.max_core_hours)
    try:
        storage.check_writable(args.out)
    except OSError as exc:
        raise InputError("--out", args.out, f"cannot write the record there ({exc})") from None
    if args.resume and args.overwrite:
        raise InputError("--resume", True, "cannot be combined with --overwrite (which starts again from t = 0)")
    from .. import dem

    root = dem.mpi_rank() == 0
    if args.resume:
        action, state = dem.resume_plan(sc, args.out)  # refuses a foreign record before LAMMPS starts
        if action == "complete":
            if root:
                sys.stderr.write(f"vane-dem: {args.out} is already complete; nothing to resume\n")
            return 0
        if root:
            sys.stderr.write(f"vane-dem: resuming {args.out} from sample {state['n_samples']} (t = {state['time']:.6g} s)\n"
                             if state else f"vane-dem: {args.out}: no checkpoint to resume from; starting from t = 0\n")
    path = dem.run(sc, args.out, progress=not args.quiet, overwrite=args.overwrite, resume=args.resume,
                   lammps_log=args.lammps_log, keep_checkpoint=args.keep_checkpoint,
                   max_core_hours=args.max_core_hours)
    if root:
        sys.stderr.write(f"vane-dem: record written to {path}\n")
    return 0


def register(subparsers) -> None:
    """Add ``scene``, ``prepare`` and ``run`` to the ``vane-dem`` parser."""
    p_scene = subparsers.add_parser("scene", help="inspect scene files")
    sub = p_scene.add_subparsers(dest="scene_command", metavar="ACTION")
    sub.required = True
    p_show = sub.add_parser("show", help="print the resolved scene and derived quantities (n_grains: after the "
                                         "vane's placement, once the packing is prepared)")
    _add_scene_args(p_show)
    p_show.add_argument("--json", action="store_true", help="JSON output")
    p_show.set_defaults(func=_show)

    p_prep = subparsers.add_parser("prepare", help="prepare (and cache) the packing of a scene")
    _add_scene_args(p_prep)
    p_prep.add_argument("--force", action="store_true", help="prepare again even if cached")
    p_prep.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_log_arg(p_prep, "the preparation (none when the packing is cached)")
    p_prep.set_defaults(func=_prepare)

    p_run = subparsers.add_parser("run", help="run the Atwood-driven vane and record to HDF5")
    _add_scene_args(p_run)
    p_run.add_argument("--out", required=True, metavar="RUN.h5", help="HDF5 record to write")
    p_run.add_argument("--overwrite", action="store_true", help="replace an existing record")
    p_run.add_argument("--resume", action="store_true",
                       help="continue an interrupted run of the same scene from its checkpoint RUN.h5.ckpt/ "
                            "(a complete record: nothing to do; no checkpoint: start from t = 0); a complete "
                            "record kept with --keep-checkpoint is extended to a longer protocol.modulation_time "
                            "(or a hold's protocol.t_w) given with --set")
    p_run.add_argument("--keep-checkpoint", action="store_true",
                       help="checkpoint after the last sample too and keep it, so that --resume can extend the run")
    p_run.add_argument("--quiet", action="store_true", help="no progress bar")
    p_run.add_argument("--max-core-hours", type=float, default=scene_mod.DEFAULT_MAX_CORE_HOURS, metavar="H",
                       help=f"refuse, before LAMMPS starts, a run estimated to cost more core-hours (steps x atoms "
                            f"x {scene_mod.COST_PER_ATOM_STEP * 1e9:.0f} ns, measured; default "
                            f"{scene_mod.DEFAULT_MAX_CORE_HOURS:g}; inf: no bound)")
    _add_log_arg(p_run, "the run (replaced; appended to by --resume, after the preparation's if it prepares)")
    p_run.set_defaults(func=_run)
