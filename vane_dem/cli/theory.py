"""``vane-dem theory predict | steady | simulate``: the fluidity model from the shell.

All arguments are SI (Pa, Hz, s, 1/s).  Every number is checked before any
work starts; a bad one gives one line naming the argument, its value and the
allowed range, and exit code 2.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from .. import provenance, storage
from ..errors import InputError, require_finite, require_int, require_positive


def _checked(parse, check, allowed: str):
    """An argparse type: ``parse`` the text, then ``check`` it with a :mod:`vane_dem.errors` validator.

    The validator's refusal becomes argparse's one-line error (exit 2), which
    names the argument; ``allowed`` is the plain-language range.
    """

    def convert(text: str):
        try:
            return check(parse(text))
        except (ValueError, InputError):
            raise argparse.ArgumentTypeError(f"{text!r} is not allowed; allowed: {allowed}") from None

    return convert


def _float(text: str) -> float:
    return float(text)


def _integer(text: str) -> int:
    # int("1e3") fails and int(1.5) would truncate: only whole numbers written as such
    return int(text.strip())


POSITIVE = _checked(_float, lambda x: require_positive("value", x), "a finite number > 0")
NONNEGATIVE = _checked(_float, lambda x: require_positive("value", x, allow_zero=True), "a finite number >= 0")
FINITE = _checked(_float, lambda x: require_finite("value", x), "any finite number")
RAMP = _checked(_float, lambda x: require_positive("value", x, allow_inf=True), "a number > 0, or inf for a step load")
SAMPLES = _checked(_integer, lambda n: require_int("value", n, lo=2, hi=10**9), "an integer in [2, 1e9]")
STEPS = _checked(_integer, lambda n: require_int("value", n, lo=1, hi=10**6), "an integer in [1, 1e6]")
SEED = _checked(_integer, lambda n: require_int("value", n, lo=0, hi=2**32 - 1), "an integer in [0, 2^32)")
MODES = _checked(_integer, lambda n: require_int("value", n, lo=1, hi=100_000), "an integer in [1, 100000]")


def _add_modulation(p, waveforms):
    p.add_argument("--sigma0", type=FINITE, required=True, help="mean stress sigma0, Pa")
    p.add_argument("--delta", type=POSITIVE, required=True,
                   help="modulation amplitude, Pa (for flatband: the noise's standard deviation)")
    p.add_argument("--freq", type=POSITIVE, required=True,
                   help="modulation frequency f_sigma, Hz (for flatband: the cut-off f_c of the flat band)")
    p.add_argument("--waveform", choices=waveforms, default="sine")
    if "flatband" in waveforms:
        p.add_argument("--seed", type=SEED, default=0, help="seed of the noise phases (flatband only)")
        p.add_argument("--n-modes", type=MODES, default=64, help="spectral lines of the flat-band noise (flatband only)")


def _add_model(p):
    p.add_argument("--G", type=POSITIVE, required=True, help="shear modulus, Pa")
    p.add_argument("--a", type=POSITIVE, required=True, help="ageing coefficient a")
    p.add_argument("--r", type=POSITIVE, required=True, help="rejuvenation coefficient r")
    p.add_argument("--model", choices=("simple", "general"), default="simple",
                   help="simple: the letter's model; general: the appendix's (needs --alpha, --lam and --nu)")
    for name, label in _EXPONENTS:
        p.add_argument(f"--{name}", type=NONNEGATIVE, default=None, help=f"general model: exponent {label}")
    p.add_argument("--json", action="store_true", help="print JSON")


_EXPONENTS = (("alpha", "alpha"), ("lam", "lambda"), ("nu", "nu"))


def _model(args):
    """The model the arguments name; exponents go with ``--model general`` and only with it."""
    from ..fluidity.models import GeneralModel, SimpleModel

    given = [f"--{n}" for n, _ in _EXPONENTS if getattr(args, n) is not None]
    if args.model == "simple":
        if given:
            raise InputError(given[0], getattr(args, given[0][2:]), "only with --model general (the simple model "
                                                                     "is (alpha, lambda, nu) = (2, 0, 2))")
        return SimpleModel(args.G, args.a, args.r)
    missing = [f"--{n}" for n, _ in _EXPONENTS if getattr(args, n) is None]
    if missing:
        raise InputError(missing[0], None, "is required with --model general (give --alpha, --lam and --nu)")
    return GeneralModel(args.G, args.a, args.r, args.alpha, args.lam, args.nu)


def _modulation(args):
    from ..fluidity.stress import modulation

    if args.waveform != "flatband":
        for flag, name, default in (("--seed", "seed", 0), ("--n-modes", "n_modes", 64)):
            if getattr(args, name, default) != default:
                raise InputError(flag, getattr(args, name), "only with --waveform flatband")
    return modulation(args.waveform, args.sigma0, args.delta, args.freq,
                      seed=getattr(args, "seed", 0), n_modes=getattr(args, "n_modes", 64))


def _emit(args, payload: dict) -> None:
    if args.json:
        sys.stdout.write(storage.to_json(payload) + "\n")
    else:
        for k, v in payload.items():
            sys.stdout.write(f"{k:>20s}  {v:.6g}\n" if isinstance(v, float) else f"{k:>20s}  {v}\n")


def _predict(args) -> int:
    from ..fluidity import stress, theory

    if args.sigma_d <= 0:
        raise InputError("--sigma-d", args.sigma_d, "must be > 0")
    pred = theory.predict(args.G, args.sigma_d, args.sigma0, stress.rms_rate(_modulation(args)))
    _emit(args, pred.as_dict())
    return 0


def _steady(args) -> int:
    from ..fluidity.steady import steady_state

    t0 = time.perf_counter()
    st = steady_state(_model(args), _modulation(args), f0=args.f0, tol=args.tol)
    out = st.as_dict()
    out["wall_time_s"] = time.perf_counter() - t0
    _emit(args, out)
    return 0


def _simulate(args) -> int:
    from ..fluidity import stress
    from ..fluidity.simulate import simulate

    model = _model(args)
    mod = _modulation(args)
    hist = stress.letter_protocol(args.ramp_rate, args.sigma0, args.t_w, mod)
    t_mod = args.periods * mod.period
    t_end = float(hist.starts[-1]) + t_mod
    overwrite = args.overwrite or _failed_record(args.out)
    if Path(args.out).exists() and not overwrite:
        raise InputError("--out", args.out, "exists already; pass --overwrite or choose another path")
    try:
        storage.check_writable(args.out)
    except OSError as exc:
        raise InputError("--out", args.out, f"cannot be written ({exc})") from None
    columns = {"time": "s", "sigma": "Pa", "f": "1/s", "gamma": "1", "gamma_dot": "1/s"}
    meta = {
        "model": model.params(),
        "protocol": {"ramp_rate": args.ramp_rate if math.isfinite(args.ramp_rate) else "inf", "sigma0": args.sigma0,
                     "t_w": args.t_w, "waveform": args.waveform, "delta": args.delta, "freq": args.freq,
                     "periods": args.periods, "f0": args.f0, "seed": getattr(args, "seed", 0)},
        "units": columns,
        "provenance": provenance.collect(),
    }
    blowup = None
    with storage.RecordWriter(args.out, kind="fluidity_simulation", columns=columns, meta=meta, overwrite=overwrite) as w:
        for tr in simulate(model, hist, t_end, args.f0, samples=args.samples, steps_per_period=args.steps_per_period):
            w.append({"time": tr.t, "sigma": tr.sigma, "f": tr.f, "gamma": tr.gamma, "gamma_dot": tr.gamma_dot})
            blowup = tr.blowup_time
        status = "complete" if blowup is None else f"complete: fluidity diverged at t = {blowup:.6g} s"
        w.set_status(status)
    if args.json:
        _emit(args, {"out": str(args.out), "samples": w.n, "t_end": t_end, "status": status,
                     "blowup_time": blowup, "units": {"t_end": "s", "blowup_time": "s"}})
    sys.stderr.write(f"vane-dem: {w.n} samples written to {args.out}\n")
    return 0


def _failed_record(path: str) -> bool:
    """True for an existing simulation record marked failed: it holds nothing worth keeping, a rerun replaces it."""
    if not Path(path).is_file():
        return False
    try:
        rec = storage.read_record(path)
    except (OSError, ValueError, KeyError):
        return False
    return rec.kind == "fluidity_simulation" and rec.status.startswith("failed")


def register(sub) -> None:
    """Add ``theory`` and its sub-commands to the CLI."""
    theory = sub.add_parser("theory", help="the fluidity model: predictions, steady states, trajectories")
    tsub = theory.add_subparsers(dest="theory_command", metavar="SUBCOMMAND", parser_class=type(theory))
    tsub.required = True

    p = tsub.add_parser("predict", help="leading-order secular-drift prediction (closed form)")
    p.add_argument("--G", type=POSITIVE, required=True, help="shear modulus, Pa")
    p.add_argument("--sigma-d", type=POSITIVE, required=True, help="dynamical threshold sigma_D, Pa")
    _add_modulation(p, ("sine", "triangle", "flatband"))
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_predict)

    p = tsub.add_parser("steady", help="exact periodic steady state of the full model")
    _add_model(p)
    _add_modulation(p, ("sine", "triangle", "flatband"))
    p.add_argument("--f0", type=NONNEGATIVE, default=0.0, help="start fluidity for periods_to_converge, 1/s")
    p.add_argument("--tol", type=POSITIVE, default=1e-10, help="relative accuracy of the period means")
    p.set_defaults(func=_steady)

    p = tsub.add_parser("simulate", help="integrate ramp -> hold -> modulation and write an HDF5 record")
    _add_model(p)
    _add_modulation(p, ("sine", "triangle", "flatband"))
    p.add_argument("--ramp-rate", type=RAMP, default=math.inf, help="stress ramp rate, Pa/s (inf: step load)")
    p.add_argument("--t-w", type=NONNEGATIVE, default=0.0, help="hold before the modulation, s")
    p.add_argument("--periods", type=POSITIVE, default=100.0, help="modulation periods to simulate")
    p.add_argument("--f0", type=POSITIVE, default=1.0, help="fluidity at t = 0, 1/s")
    p.add_argument("--samples", type=SAMPLES, default=5000, help="output samples, uniform in time")
    p.add_argument("--steps-per-period", type=STEPS, default=64, help="integration steps per modulation period")
    p.add_argument("--out", required=True, help="HDF5 file to write")
    p.add_argument("--overwrite", action="store_true")
    p.set_defaults(func=_simulate)
