"""``vane-dem study SCENE --out DIR`` and ``vane-dem demo``: the letter's measurement end to end.

SCENE is a scene with a ``[study]`` table (see :mod:`vane_dem.study`);
``--set`` overrides scene fields and ``study.<field>`` (e.g. ``--set
'study.sigma0=[3.0,5.0]'``).  Runs go in parallel on the local cores
(``--workers``) or to a Dask scheduler (``--scheduler tcp://host:8786``,
needs ``pip install 'vane_dem[dask]'``; the address is checked, and the
scheduler must answer within a few seconds, before anything runs).
Rerunning into the same DIR reuses every run that had finished.
Figures are PNG; ``--format svg`` (or ``pdf``, or ``svg,pdf``) writes each
also as a vector file beside it.

stdout: the fit-free headline (sigma_D measured, the lock-in G', eta_ratio
with its interval and status) and the verdict table, in at most 30 lines;
``--json`` the same as JSON.  Progress goes to stderr.

Exit codes: 0 when the study measured its points; 1 when a run failed, or
when it could measure nothing it was asked (no replica has a plan, e.g. no
threshold below ``study.threshold_sigma_max``, so no point): the reason is
one line on stderr, and the summary files are written all the same.
"""

from __future__ import annotations

import argparse
import sys

from pathlib import Path
from typing import TYPE_CHECKING

from .. import scene as scene_mod
from . import output

if TYPE_CHECKING:
    from ..study.schema import StudySummary


def _common(p: argparse.ArgumentParser, out_default: str | None) -> None:
    if out_default is None:
        p.add_argument("--out", required=True, metavar="DIR", help="output folder (resumable)")
    else:
        p.add_argument("--out", default=out_default, metavar="DIR", help=f"output folder (default {out_default})")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scene or study field (repeatable)")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="local worker processes (default: cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler address (tcp://HOST:PORT, tls://, ws://, ...) instead of local workers; "
                        "needs vane_dem[dask]")
    p.add_argument("--quiet", action="store_true", help="no progress output on stderr")
    p.add_argument("--json", action="store_true",
                   help="print the headline, the verdict and each point's fit-free results as JSON instead of text")
    p.add_argument("--format", dest="formats", action="append", type=_formats, default=None, metavar="FMT[,FMT]",
                   help="figure formats besides PNG, which is always written (report.md links it): svg, pdf; "
                        "comma-separated or repeated, e.g. '--format svg' writes fig_*.svg beside each fig_*.png")


def _formats(text: str) -> tuple[str, ...]:
    """``--format svg,pdf`` -> ``("svg", "pdf")``; an unknown format is refused at parse time (exit 2)."""
    from ..study.products.per_replica import FIGURE_FORMATS

    out = tuple(f.strip().lower() for f in text.split(",") if f.strip())
    bad = [f for f in out if f not in FIGURE_FORMATS]
    if bad or not out:
        raise argparse.ArgumentTypeError(f"{text!r}: figure formats are {', '.join(FIGURE_FORMATS)}")
    return out


def _go(scene_name: str, args: argparse.Namespace) -> int:
    from .. import study
    from ..errors import require_int

    if args.workers is not None:
        require_int("--workers", args.workers, lo=1)
    overrides = dict(scene_mod.parse_override(s) for s in (args.set or []))
    sc, spec = study.load_study(scene_name, overrides)
    formats = ("png", *(f for group in args.formats or () for f in group))
    scheduler = None
    if args.scheduler is not None:
        from ..study.running.execute import check_scheduler

        # before the packing: a wrong address must not cost a pour and a settling first
        scheduler = check_scheduler(args.scheduler)
    tree = study.run_study(sc, spec, args.out, workers=args.workers, scheduler=scheduler,
                           progress=not args.quiet, figure_formats=formats)
    summary = tree.as_json()
    if args.json:
        output.emit_json(brief(tree, args.out))
    else:
        sys.stdout.write("\n".join(brief_text(tree, args.out)) + "\n")
    nothing = unmeasured(summary)
    if nothing:
        sys.stderr.write(f"vane-dem study: nothing measured: {nothing} (summary in {args.out})\n")
        return 1
    failed = [k for k, v in summary["runs"].items() if not v.get("ok")]
    if failed:
        sys.stderr.write(f"vane-dem study: runs failed: {', '.join(failed)} (see report.md)\n")
        return 1
    return 0


#: what --json gives of each point: its name, states, and the fit-free results (the fit's under names that say so)
POINT_KEYS = ("name", "sigma0", "delta", "freq", "states", "gamma_dot_inf", "strain_per_cycle", "eta_dem",
              "eta_dem_ci", "eta_pred_measured", "eta_pred_measured_ci", "ratio_measured")


def brief(summary: StudySummary, out: str) -> dict:
    """The machine form of what the study prints: the fit-free headline, the verdict, the points, where it all is.

    Read from the result tree, as :func:`brief_text` is.  ``sigma_D_measured``,
    ``G_inphase`` and ``sigma_Y`` are summary.json's intervals as they stand
    (with drops from a flow, ``sigma_D_arrest`` and ``threshold_hysteresis``
    beside them); the fit's values appear only as ``fit`` (its sigma_D with G
    fixed to the lock-in modulus) and per point as ``eta_pred_fit`` and ``ratio_fit``.
    """
    def js(node):
        return None if node is None else node.as_json()

    points = []
    for p in summary.points:
        data = p.as_json()
        q = {k: data.get(k) for k in POINT_KEYS}
        q.update(eta_pred_fit=data.get("eta_pred"), ratio_fit=data.get("ratio"))
        points.append(q)
    arrest = ({} if summary.sigma_D_arrest is None else
              {"sigma_D_arrest": js(summary.sigma_D_arrest), "threshold_hysteresis": js(summary.threshold_hysteresis)})
    return {"out": str(out), "report": str(Path(out) / "report.md"), "scene": summary.scene,
            "replicas": summary.replicas, "sigma_D_measured": js(summary.sigma_D_measured), **arrest,
            "G_inphase": js(summary.G_inphase), "sigma_Y": js(summary.sigma_Y),
            "verdict": {k: js(v) for k, v in summary.verdict.items()}, "points": points,
            "fit": {"sigma_D": js(summary.fit_fixed_G.sigma_D), "method": summary.fit_fixed_G.method},
            "units": {"sigma_D_measured": "Pa", "G_inphase": "Pa", "sigma_Y": "Pa", "points.sigma0": "Pa",
                      **({"sigma_D_arrest": "Pa", "threshold_hysteresis": "1"} if arrest else {}),
                      "points.delta": "Pa", "points.freq": "Hz", "points.gamma_dot_inf": "1/s",
                      "points.eta_dem": "Pa s", "points.eta_pred_measured": "Pa s", "points.eta_pred_fit": "Pa s"}}


def brief_text(summary: StudySummary, out: str) -> list[str]:
    """What the study prints on stdout: the fit-free headline and the verdict table (at most 30 lines).

    Read from the result tree, as report.md is (:func:`vane_dem.study.products.over_replicas.headline`).
    """
    from ..study.products.over_replicas import headline, verdict_text

    n_points, n = len(summary.points), summary.replicas
    return [f"study of scene `{summary.scene}`: {n} replica{'' if n == 1 else 's'}, "
            f"{n_points} point{'' if n_points == 1 else 's'}; report: {Path(out) / 'report.md'}",
            *headline(summary), "", *verdict_text(summary.verdict)]


def unmeasured(summary: dict) -> str | None:
    """Why a study's summary (``summary.json`` data) holds no measured point, or None where it holds some.

    Every replica without a plan (its threshold ramp gave no sigma_Y, or its
    points could not be driven) means no run measured anything, and no point
    is in the summary; the reasons are the replicas' own, said once each.
    """
    if summary.get("points"):
        return None
    entries = summary.get("replica_list") or []
    reasons: dict[str, list[str]] = {}
    for e in entries:
        if e.get("reason"):
            reasons.setdefault(" ".join(str(e["reason"]).split()), []).append(f"r{e['index']:02d}")
    if not reasons:
        return "no point in the summary"
    said = "; ".join(f"{', '.join(names)}: {why}" for why, names in reasons.items())
    hint = ("; raise study.threshold_sigma_max" if any(why.startswith("no sigma_Y") for why in reasons) else "")
    planned = len(entries) - sum(len(v) for v in reasons.values())
    head = "no replica prepared a plan" if planned == 0 else f"no point within reach ({planned} replicas planned)"
    return f"{head} ({said}){hint}"


def _with_study() -> list[str]:
    """The bundled scenes that carry a [study] table (the others need one added before `vane-dem study`)."""
    return [n for n in scene_mod.BUNDLED if "\n[study]" in "\n" + scene_mod.scene_path(n).read_text()]


def _study(args: argparse.Namespace) -> int:
    return _go(args.scene, args)


def _demo(args: argparse.Namespace) -> int:
    return _go("demo", args)


def register(subparsers) -> None:
    """Add ``study`` and ``demo`` to the ``vane-dem`` parser."""
    p = subparsers.add_parser("study", help="sigma_Y, creep, modulated runs, fluidity fit, secular-drift comparison")
    p.add_argument("scene", metavar="SCENE",
                   help=f"scene TOML with a [study] table, or a bundled name ({', '.join(scene_mod.BUNDLED)}; "
                        f"{' and '.join(_with_study())} have a [study] table)")
    _common(p, None)
    p.set_defaults(func=_study)
    d = subparsers.add_parser("demo", help="the study of the small bundled scene 'demo' (a few minutes), "
                                           "as `vane-dem study demo`")
    _common(d, "demo_out")
    d.set_defaults(func=_demo)
