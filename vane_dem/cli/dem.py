"""``vane-dem scene show | prepare | run``: the DEM vane rheometer from the shell.

SCENE is a TOML file or a bundled name (``default``, ``tiny``, ``demo``,
``letter``).  ``--set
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

stdout: ``scene show`` the resolved scene with units (its ``[study]`` table
validated as ``vane-dem study`` validates it), ``prepare`` one line ("cached"
or "prepared in N s"), ``run`` one line (status, samples, final strain, wall
time); ``--json`` the machine form of each.  Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from .. import scene as scene_mod
from .. import storage
from ..errors import InputError
from . import output

#: units of the derived quantities ``scene show`` prints (a name not here is a count or dimensionless)
DERIVED_UNITS = {"rayleigh_time": "s", "dt": "s", "inertial_time": "s", "lithostatic_pressure": "Pa",
                 "inertia_eff": "kg m^2", "inertia_vane": "kg m^2", "vane_mass": "kg", "stress_per_torque": "1/m^3",
                 "strain_per_angle": "1/rad", "fill_height": "m", "mass": "kg", "torque0": "N m",
                 "buoyancy_mean": "N", "delta_torque": "N m", "delta": "Pa", "ramp_time": "s", "duration": "s"}
#: units of the [study] fields that have one (sigma0 in Pa only where the levels are absolute)
STUDY_UNITS = {"t_w": "s", "modulation_time": "s", "threshold_ramp_rate": "Pa/s", "threshold_sigma_max": "Pa",
               "fit_skip": "s", "rest_window": "s", "probe_rest_window": "s"}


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
    p.add_argument("scene", metavar="SCENE",
                   help=f"scene TOML file or bundled name ({', '.join(scene_mod.BUNDLED)})")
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


def _field_units(sc: scene_mod.Scene) -> dict[str, dict[str, str]]:
    """Each scene section's field units, from the schema's metadata (``""``: dimensionless or text)."""
    out = {}
    for f in dataclasses.fields(sc):
        sec = getattr(sc, f.name)
        if dataclasses.is_dataclass(sec):
            out[f.name] = {g.name: g.metadata.get("unit", "") for g in dataclasses.fields(sec)}
    return out


def _study_table(args: argparse.Namespace) -> dict | None:
    """The scene's ``[study]`` table validated as ``vane-dem study`` validates it, or None where it has none.

    A bad key or value is refused here too (exit 2), so that ``scene show``
    never shows a table the study would refuse.
    """
    overrides = dict(scene_mod.parse_override(s) for s in (args.set or []))
    raw, _ = scene_mod.read_raw(args.scene, overrides)
    if "study" not in raw:
        return None
    from ..study.specify.spec import load_study

    return load_study(args.scene, overrides)[1].as_dict()


def _value(v, unit: str = "") -> str:
    text = f"{v:.6g}" if isinstance(v, float) else ("none" if v is None else str(v))
    return text + (f" {unit}" if unit and v is not None else "")


def _show(args: argparse.Namespace) -> int:
    sc = _load(args)
    table = _study_table(args)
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
        if table is not None:
            out["study"] = table
        output.emit_json(out)
        return 0
    units = _field_units(sc)
    lines = [f"scene {sc.name} (SI units)"]
    for name, sec in sc.to_dict().items():
        if isinstance(sec, dict):
            lines.append(f"[{name}]")
            lines += [f"  {k} = {_value(v, units.get(name, {}).get(k, ''))}" for k, v in sec.items()]
        else:
            lines.append(f"{name} = {_value(sec)}")
    if table is not None:
        lines.append("[study]  # as `vane-dem study` reads it (levels and amplitudes relative where sigma0_fraction is set)")
        study_units = dict(STUDY_UNITS, sigma0="" if table.get("sigma0_fraction") else "Pa")
        for k, v in table.items():
            note = ""
            if k == "points":
                note = f"  # [delta{' / sigma0' if table.get('delta_fraction') else ' in Pa'}, f in Hz]"
            elif k == "sigma0_fraction" and v:
                note = "  # of each replica's own sigma_Y"
            lines.append(f"  {k} = {_value(v, study_units.get(k, '') if v != [] else '')}{note}")
    lines.append("[derived]")
    for k, v in der.items():
        if k == "n_grains_note" or k == "units":
            continue
        if k == "n_grains":
            lines.append(f"  n_grains = {'unknown' if v is None else v}  # {note}")
        else:
            lines.append(f"  {k} = {_value(v, DERIVED_UNITS.get(k, ''))}")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def _prepare(args: argparse.Namespace) -> int:
    sc = _load(args, study_ok=False)
    from .. import dem

    cached = not args.force and dem.cached_packing(sc) is not None
    t0 = time.perf_counter()
    pk = dem.prepare(sc, progress=not args.quiet, force=args.force, lammps_log=args.lammps_log)
    wall = time.perf_counter() - t0
    if dem.mpi_rank() == 0:
        if cached and args.lammps_log:
            sys.stderr.write(f"vane-dem: the packing is cached, LAMMPS did not run: no log written to "
                             f"{args.lammps_log} (--force prepares again)\n")
        if args.json:
            # stats are the packing's own (its preparation's timings included), this call's wall time beside them
            output.emit_json({"key": pk.key, "data_file": str(pk.data_file), "cached": cached, "wall_s": wall,
                              "stats": pk.stats, "units": {"wall_s": "s"}})
        else:
            how = "cached" if cached else f"prepared in {wall:.3g} s"
            sys.stdout.write(f"packing {pk.key}: {how}; {pk.stats.get('n_grains', '?')} grains after the vane's "
                             f"placement; {pk.data_file}\n")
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
    if not (args.resume or args.overwrite) and Path(args.out).exists():
        raise InputError("--out", args.out, "exists; --overwrite replaces it, --resume continues it")
    from .. import dem

    root = dem.mpi_rank() == 0
    if args.resume:
        action, state = dem.resume_plan(sc, args.out)  # refuses a foreign record before LAMMPS starts
        if action == "complete":
            if root:
                sys.stderr.write(f"vane-dem: {args.out} is already complete; nothing to resume\n")
                _run_result(args, Path(args.out), None)
            return 0
        if root:
            sys.stderr.write(f"vane-dem: resuming {args.out} from sample {state['n_samples']} (t = {state['time']:.6g} s)\n"
                             if state else f"vane-dem: {args.out}: no checkpoint to resume from; starting from t = 0\n")
    t0 = time.perf_counter()
    path = dem.run(sc, args.out, progress=not args.quiet, overwrite=args.overwrite, resume=args.resume,
                   lammps_log=args.lammps_log, keep_checkpoint=args.keep_checkpoint,
                   max_core_hours=args.max_core_hours)
    if root:
        _run_result(args, Path(path), time.perf_counter() - t0)
    return 0


def _run_result(args: argparse.Namespace, path: Path, wall: float | None) -> None:
    """The run's one line (status, samples, final strain and time, wall time), or its JSON form."""
    rec = storage.read_record(path)
    n = len(rec["time"])
    gamma = float(rec["gamma"][-1]) if n else None
    t_end = float(rec["time"][-1]) if n else None
    if args.json:
        output.emit_json({"out": str(path), "status": rec.status, "samples": n, "gamma_final": gamma,
                          "time_final": t_end, "wall_s": wall, "units": {"gamma_final": "1", "time_final": "s",
                                                                         "wall_s": "s"}})
        return
    end = "no sample" if not n else f"gamma = {gamma:.4g} at t = {t_end:.4g} s"
    took = "nothing run" if wall is None else f"{wall:.3g} s wall"
    sys.stdout.write(f"{rec.status}: {n} sample{'' if n == 1 else 's'}, {end}, {took}; {path}\n")


def register(subparsers) -> None:
    """Add ``scene``, ``prepare`` and ``run`` to the ``vane-dem`` parser."""
    p_scene = subparsers.add_parser("scene", help="inspect scene files")
    sub = p_scene.add_subparsers(dest="scene_command", metavar="ACTION")
    sub.required = True
    p_show = sub.add_parser("show", help="print the resolved scene with units, its [study] table (validated) and "
                                         "its derived quantities (n_grains: after the vane's placement, once the "
                                         "packing is prepared)")
    _add_scene_args(p_show)
    p_show.add_argument("--json", action="store_true", help="print JSON instead of the annotated table")
    p_show.set_defaults(func=_show)

    p_prep = subparsers.add_parser("prepare", help="prepare (and cache) the packing of a scene")
    _add_scene_args(p_prep)
    p_prep.add_argument("--force", action="store_true", help="prepare again even if cached")
    p_prep.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p_prep.add_argument("--json", action="store_true", help="print the packing's key, file and statistics as JSON")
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
    p_run.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p_run.add_argument("--json", action="store_true", help="print the run's status, samples and wall time as JSON")
    p_run.add_argument("--max-core-hours", type=float, default=scene_mod.DEFAULT_MAX_CORE_HOURS, metavar="H",
                       help=f"refuse, before LAMMPS starts, a run estimated to cost more core-hours (steps x atoms "
                            f"x {scene_mod.COST_PER_ATOM_STEP * 1e9:.0f} ns, measured; default "
                            f"{scene_mod.DEFAULT_MAX_CORE_HOURS:g}; inf: no bound)")
    _add_log_arg(p_run, "the run (replaced; appended to by --resume, after the preparation's if it prepares)")
    p_run.set_defaults(func=_run)
