"""Checkpoints of a driven run, and where a run starts: t = 0 or the last checkpoint.

What a checkpoint holds
-----------------------
Every ``Scene.checkpoint_samples`` samples (``numerics.checkpoint_interval``
of simulated time rounded to whole samples; 0 = duration / 50, ``inf`` =
none) the run writes a checkpoint into ``<out>.ckpt/`` beside the record:

* ``ckpt-<n>.restart``: LAMMPS ``write_restart``: atoms (x, v, omega,
  radius, mass, image flags, in memory order), box, groups, step counter,
  simulated time, timestep, and the tangential contact history of the pair
  style (fix neigh/history) and of the wall (fix wall/gran/region);
* ``ckpt-<n>.restart.rigid``: written by fix rigid next to it (because the
  body comes from an ``infile``): centre, inertia tensor, centre velocity
  and angular momentum to 17 digits;
* ``state.json``: the Python side: samples done, step, time, the unwrapped
  angle alpha and the last raw angle, wall time, tip atom and its squared
  lever arm (the drive's, to 17 digits, for a resume bit for bit), names of the two
  files with their byte lengths and SHA-256, byte length of the trajectory
  dump, and under ``previous`` the same of the checkpoint before it.

Atomicity and damage
--------------------
The two LAMMPS files get new names; ``state.json`` is replaced atomically
(temp + rename) once both are complete and their checksums taken; only
then are the files of the checkpoint before the previous one deleted: two
checkpoints are kept.  A kill at any moment leaves at least one complete
checkpoint that ``state.json`` points to.  Before LAMMPS reads a
checkpoint its files are checked against their sizes and checksums (LAMMPS
``read_restart`` spins on a damaged file); a damaged latest checkpoint
falls back to the previous one, said in one line on stderr, and a record
with no whole checkpoint is run again from t = 0.

Resume
------
``run(..., resume=True)``, ``vane-dem run ... --resume``:
``lammps_inputs/resume.in`` reads the restart and defines regions, fixes and
computes again in the same order as a fresh start (``stage.in``); fix rigid
reads the ``.rigid`` file.  The record is reopened and truncated to the
checkpoint's sample count (a killed SWMR writer leaves the file flagged open,
so :meth:`vane_dem.storage.RecordWriter.reopen` copies it to a fresh file
first), the dump is truncated to its length at the checkpoint, and the loop
continues with the saved alpha.  So that the resumed run is the
uninterrupted run *bit for bit*, the uninterrupted run does at each
checkpoint what a resume does: it re-reads the ``.rigid`` file (fix rigid
redefined in place, ``reinit no``) and sets the next chunk up (``pre yes``:
neighbour lists rebuilt, atoms sorted).  The restart itself is written right
after a setup (``run 0``) and without ``write_restart``'s own init
(``noinit``): under MPI that init moves atoms between ranks after the last
neighbour list was built, and fix neigh/history then files the contact
history of the wrong pairs, in the file and in the running instance alike
(a 2-rank run left the serial one by 2e-3 one sample after a checkpoint).  Consequence: runs of one scene with
different checkpoint intervals agree only statistically (round-off at each
checkpoint, amplified by the chaotic dynamics), runs with the same interval
agree exactly.  A completed run deletes its checkpoint; a failed run keeps
it.  Resuming a complete record does nothing; a record without checkpoint
(killed before the first) is run again from t = 0; a record of another
scene is refused (:class:`InputError`).  Never resume while the first run
is still going.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from .. import storage
from ..errors import InputError, NewerLayoutError, RunError
from ..scene import Scene, differences, packing_key, packing_mismatch, same_packing
from .profile import Lammps, lammps_path, say_once
from .templates import RIGID


def checkpoint_dir(out_path: str | os.PathLike) -> Path:
    """The checkpoint folder of a record: ``<out>.ckpt/`` beside it."""
    out = Path(out_path)
    return out.parent / f"{out.name}.ckpt"


def file_digest(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes, hex."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def _damage(ck: Path, state: Mapping[str, Any]) -> str | None:
    """Why the checkpoint ``state`` describes is unusable (a file missing, of another size or checksum), or None."""
    sums = state.get("sha256") or {}
    sizes = state.get("bytes") or {}
    for k in ("restart", "rigid"):
        f = ck / str(state.get(k, ""))
        if not state.get(k) or not f.is_file():
            return f"its {k} file {f.name or '?'} is missing"
        if k in sizes and f.stat().st_size != int(sizes[k]):
            return f"{f.name} holds {f.stat().st_size} bytes, not the {sizes[k]} written"
        if k in sums and file_digest(f) != sums[k]:
            return f"{f.name} differs from the checksum written with it"
    return None


def read_checkpoint(out_path: str | os.PathLike, *, say=None) -> dict[str, Any] | None:
    """The newest whole checkpoint of a record (``<out>.ckpt/state.json``), or None.

    A checkpoint is used only whole: both LAMMPS files present with the
    size and SHA-256 written beside them (checked before LAMMPS reads a
    byte of them: LAMMPS ``read_restart`` spins on a damaged file).  The
    latest is tried first, then the one before it (two are kept); falling
    back is said through ``say`` (one line).  None when none is whole, or
    ``state.json`` is unreadable.

    Parameters
    ----------
    out_path : path-like
        The record.
    say : callable, optional
        Receives one line when a damaged checkpoint is passed over.
    """
    path = checkpoint_dir(out_path) / "state.json"
    if not path.is_file():
        return None
    try:
        latest = json.loads(path.read_text())
    except (OSError, ValueError):
        if say is not None:
            say(f"{path} is unreadable: no checkpoint to resume from")
        return None
    if not isinstance(latest, dict):
        return None
    ck = checkpoint_dir(out_path)
    candidates = [latest] + ([latest["previous"]] if isinstance(latest.get("previous"), dict) else [])
    for i, state in enumerate(candidates):
        why = _damage(ck, state)
        if why is None:
            return {k: v for k, v in state.items() if k != "previous"}
        if say is not None:
            then = (f"resuming from the one before it (sample {candidates[i + 1].get('n_samples')})"
                    if i + 1 < len(candidates) else "no whole checkpoint is left")
            say(f"checkpoint at sample {state.get('n_samples')} in {ck} is damaged ({why}); {then}")
    return None


#: the fields an extension may lengthen (see "Extension" above)
_LENGTHS = ("protocol.modulation_time", "protocol.t_w")


def extends(sc: Scene, old: Scene | Mapping[str, Any]) -> bool:
    """Whether ``sc`` is the scene ``old`` run longer, so that a record of ``old`` can be extended to it.

    True when the two differ only in ``protocol.modulation_time`` (both
    modulated, ``sc``'s longer) or, for holds without modulation, only in
    ``protocol.t_w`` (``sc``'s longer).  The drive before the old end is then
    the same: the torque formula does not depend on either length.
    """
    diff = differences(sc, old)
    if len(diff) != 1 or diff[0] not in _LENGTHS:
        return False
    prot = (old.to_dict() if isinstance(old, Scene) else old).get("protocol", {})
    try:
        old_mt, old_tw = float(prot["modulation_time"]), float(prot["t_w"])
    except (KeyError, TypeError, ValueError):
        return False
    p = sc.protocol
    if diff[0] == "protocol.modulation_time":
        return old_mt > 0 and p.modulation_time > old_mt
    return old_mt == 0 and p.modulation_time == 0 and p.t_w > old_tw


def resume_plan(sc: Scene, out_path: str | os.PathLike,
                packing: Any = None) -> tuple[str, dict[str, Any] | None]:
    """What ``run(..., resume=True)`` will do, decided before LAMMPS starts.

    Returns
    -------
    (action, state)
        ``("fresh", None)``: no record, or a record without a usable
        checkpoint (killed before the first one): the run starts from t = 0
        and rewrites the record.  ``("complete", None)``: the record is
        complete, nothing to do.  ``("resume", state)``: continue from the
        checkpoint ``state``; also a complete record of a shorter run of
        ``sc`` (:func:`extends`) with its final checkpoint kept: the
        extension starts from there.

    Raises
    ------
    InputError
        The record is not a vane_dem DEM record, or was written for another
        scene, complete or not (resuming must reproduce the uninterrupted run),
        or on other grains than ``packing`` (the cache entry the run starts
        from; the SHA-256 of its data file); or it is a shorter run of ``sc``
        that cannot be extended (stopped early, or its final checkpoint was
        not kept).
    NewerLayoutError
        A newer vane_dem wrote the record (it is left as it is).
    """
    out = Path(out_path)
    if not out.exists():
        return "fresh", None
    try:
        rec = storage.read_record(out)
    except NewerLayoutError:
        raise
    except (OSError, ValueError, KeyError) as exc:
        raise InputError("--out", str(out), f"cannot be resumed: not a readable vane_dem record ({exc})") from None
    if rec.kind != "dem_run":
        raise InputError("--out", str(out), f"cannot be resumed: a {rec.kind!r} record, not a DEM run")
    # the scene first: "nothing to resume" would be a lie about a record of another scene
    old = rec.meta.get("scene", {})
    longer = extends(sc, old)
    diff = [] if longer else differences(sc, old)
    if diff:
        raise InputError("SCENE", ", ".join(diff[:4]), f"differs from the scene of the record {out} being resumed; "
                                                        f"resume with the same scene and --set options")
    # a record of an older preparation recipe must not be continued beside runs on the new packing
    if not same_packing(sc, rec.meta):
        raise InputError("--out", str(out), f"was run on packing {rec.meta['packing']['key']}, not on this scene's "
                                            f"{packing_key(sc)} (the preparation changed since): run it again "
                                            f"without --resume")
    other = packing_mismatch(rec.meta, getattr(packing, "stats", None))
    if other is not None:
        raise InputError("--out", str(out), f"{other}: a run continued on other grains would mix two packings; "
                                            f"run it again without --resume")
    if longer:
        return _extension_plan(out, rec)
    if rec.outcome.complete:
        return "complete", None
    state = read_checkpoint(out, say=say_once)
    if state is None:
        return "fresh", None
    if len(rec) < state["n_samples"]:
        raise InputError("--out", str(out), f"holds {len(rec)} samples, fewer than its checkpoint's "
                                            f"{state['n_samples']}; run again with --overwrite")
    return "resume", state


def _extension_plan(out: Path, rec: storage.Record) -> tuple[str, dict[str, Any]]:
    """``("resume", state)`` from the final checkpoint of a complete shorter record, or why it cannot be extended."""
    if rec.status != "complete":
        why = ("it ended early" if rec.outcome.complete else "it is not complete")
        raise InputError("--out", str(out), f"holds a shorter run of this scene but cannot be extended: {why} "
                                            f"(status {rec.status!r}); run again with --overwrite")
    state = read_checkpoint(out)
    if state is None or int(state["n_samples"]) != len(rec):
        raise InputError("--out", str(out), "holds a shorter run of this scene without its final checkpoint "
                                            "(run with keep_checkpoint / --keep-checkpoint to extend it later); "
                                            "run again with --overwrite")
    return "resume", state


@dataclass(frozen=True)
class Start:
    """Where a run starts: t = 0, or a checkpoint (``restart`` set).

    Attributes
    ----------
    samples : int
        Samples already in the record.
    step : int
        LAMMPS step of the last of them.
    time : float
        Its simulated time, s.
    alpha : float
        Unwrapped vane angle then, rad.
    prev_raw : float
        Raw angle of the tip sphere then, rad (NaN at t = 0 until the tip is located).
    wall_time : float
        Wall-clock seconds spent so far.
    tip : int
        Atom ID of the blade-tip sphere that tracks the angle and carries the
        drive (0 at t = 0 until located).
    lever2 : float
        Squared distance of that sphere from the axis, m^2 (0 until located;
        constant while the vane turns about its fixed axis).
    dump_bytes : int or None
        Length of the trajectory dump at the checkpoint.
    restart, rigid : Path or None
        The checkpoint's LAMMPS restart and rigid-body files.
    """

    samples: int = 0
    step: int = 0
    time: float = 0.0
    alpha: float = 0.0
    prev_raw: float = math.nan
    wall_time: float = 0.0
    tip: int = 0
    lever2: float = 0.0
    dump_bytes: int | None = None
    restart: Path | None = None
    rigid: Path | None = None

    @property
    def resumed(self) -> bool:
        """True when the run continues from a checkpoint."""
        return self.restart is not None

    @classmethod
    def from_checkpoint(cls, out_path: str | os.PathLike, state: dict[str, Any]) -> Start:
        """The start a committed checkpoint ``state`` (:func:`read_checkpoint`) describes."""
        ck = checkpoint_dir(out_path)
        return cls(samples=int(state["n_samples"]), step=int(state["step"]), time=float(state["time"]),
                   alpha=float(state["alpha"]), prev_raw=float(state["prev_raw"]),
                   wall_time=float(state["wall_time"]), tip=int(state["tip"]),
                   lever2=float(state.get("lever2", 0.0)),
                   dump_bytes=int(state.get("dump_bytes") or 0), restart=ck / state["restart"],
                   rigid=ck / state["rigid"])


def write_checkpoint(lmp: Lammps, ckdir: Path, dump_path: Path | None, state: dict[str, Any]) -> dict[str, Any]:
    """Write a checkpoint after sample ``state["n_samples"]`` and continue from it.

    The restart and body files get new names; ``state.json`` is replaced
    atomically once both are complete, and only then are the previous
    checkpoint's files removed: a kill at any moment leaves one complete
    checkpoint.  The running instance then re-reads the body state exactly
    as a resumed one would (same fix ID, same place in the fix list); the
    next chunk must set the fixes up (``pre yes``).

    Parameters
    ----------
    lmp : Lammps
    ckdir : Path
        The checkpoint folder (:func:`checkpoint_dir`).
    dump_path : Path or None
        The trajectory dump, whose length is saved; None without a dump.
    state : dict
        ``n_samples``, ``step``, ``time``, ``alpha``, ``prev_raw``,
        ``wall_time``, ``tip``, ``lever2``.

    Returns
    -------
    dict
        The state as ``state.json`` holds it (file names, sizes and
        checksums added; on ranks other than 0, without sizes and checksums).
    """
    name = f"ckpt-{state['n_samples']:09d}.restart"
    if lmp.root:
        ckdir.mkdir(parents=True, exist_ok=True)
    # Under MPI, write_restart's own init moves atoms between ranks and rebuilds the ghosts, then has fix
    # neigh/history copy the contact history out of the neighbour list built before that move: partners are
    # looked up at stale indices and the history lands on the wrong pairs (2e-3 in alpha one sample later
    # on 2 ranks; serial moves nothing).  So: set up here (atoms exchanged and sorted, list rebuilt, history
    # restored), then write without that init: the history comes from a list that matches the atoms, and
    # each rank's chunk of the file is its atoms in the order a resumed run reads them back.
    lmp.run(0, post=False)
    lmp.command(f"write_restart {lammps_path(ckdir / name)} noinit")  # fix rigid (infile) adds <name>.rigid
    state = {**state, "restart": name, "rigid": f"{name}.rigid", "written": storage.now(),
             "dump_bytes": dump_path.stat().st_size if (dump_path is not None and lmp.root and dump_path.exists())
             else None}
    RIGID.run(lmp, {"bodyfile": lammps_path(ckdir / state["rigid"])})
    if lmp.root:
        files = {k: ckdir / state[k] for k in ("restart", "rigid")}
        for k, f in files.items():
            if not f.is_file() or f.stat().st_size == 0:  # LAMMPS does not report a write that failed (full disk)
                raise RunError(f"checkpoint: LAMMPS wrote no {k} file {f} (is the disk full?)")
        state["bytes"] = {k: f.stat().st_size for k, f in files.items()}
        state["sha256"] = {k: file_digest(f) for k, f in files.items()}
        previous = read_checkpoint(ckdir.parent / ckdir.name[: -len(".ckpt")])
        if previous is not None:  # kept whole beside the new one: a damaged latest falls back to it
            state["previous"] = previous
        storage.write_json(ckdir / "state.json", state)
        keep = {"state.json", state["restart"], state["rigid"]}
        if previous is not None:
            keep |= {previous["restart"], previous["rigid"]}
        for p in ckdir.iterdir():
            if p.name not in keep:
                storage.remove_file(p)
    return state


