"""``vane-dem theory predict | steady | simulate``: the fluidity model from the shell.

All arguments are SI (Pa, Hz, s, 1/s).  Every number is checked before any
work starts; a bad one gives one line naming the argument, its value and the
allowed range, and exit code 2.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

from .. import provenance, storage
from . import output
from ..errors import InputError, RunError, require_finite, require_int, require_positive

# Every dimensional input (Pa, Hz, s, 1/s; a and r) must lie within [SCALE_LO, SCALE_HI] in magnitude: the engine
# multiplies and squares products of several of them (k sigma_dot^2 h = r omega^2 delta^2 h / G^2 is already of
# degree 8) before it normalises, and 1e+-100 keeps such products well inside a double's 1e+-308 while covering
# every physical packing by many decades.
SCALE_LO, SCALE_HI = 1e-100, 1e100
_EPS = 2.0**-52  # double precision's unit roundoff x 2
# the model's own scales (sigma_D, k = r/G^2, sigma_dot/sigma_D, ...) get the same room once more
DERIVED_LO, DERIVED_HI = 1e-200, 1e200
# the general model raises fluidities spanning 1e-10..1e3 1/s to these powers: beyond 10 they leave double range
EXPONENT_MAX = 10.0
# relative uncertainty of the steady state's fixed point allowed before it is refused: the module's own
# "converged" (periods_to_converge is counted to 1e-6 of the fixed point, meaningless beyond it)
FIXED_POINT_RTOL = 1e-6
# simulate's memory ceiling: a fixed 2 GiB (the chunked integrator needs ~100 MB for ordinary runs, so more
# means a request it is not built for), lowered to a quarter of the physical RAM on a small machine so that a
# refused run never starts swapping a shared host
MEMORY_LIMIT = 2 * 1024**3
NODE_BYTES = 400  # measured peak ~300 B per integration node (Magnus steps, prefix products, temporaries)
# integration nodes a simulation may take in all: at the ~4e5 nodes/s measured on the project's 2-core
# machine 1e10 is about 7 hours; more is a run that would not end in a working day, refused up front
MAX_NODES = 1e10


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
    p.add_argument("--waveform", choices=waveforms, default="sine",
                   help="shape of the modulation (default sine; flatband: band-limited noise)")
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
    p.add_argument("--json", action="store_true", help="print JSON instead of one line per quantity")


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


def _memory_limit() -> int:
    """Bytes a simulation may hold: :data:`MEMORY_LIMIT`, or a quarter of the physical RAM if that is less."""
    try:
        ram = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):
        return MEMORY_LIMIT
    return min(MEMORY_LIMIT, ram // 4) if ram > 0 else MEMORY_LIMIT


_FLAGS = {"G": "--G", "a": "--a", "r": "--r", "sigma_d": "--sigma-d", "sigma0": "--sigma0", "delta": "--delta",
          "freq": "--freq", "f0": "--f0", "ramp_rate": "--ramp-rate", "t_w": "--t-w"}


def _check_scales(args) -> None:
    """Refuse any dimensional input whose magnitude leaves [SCALE_LO, SCALE_HI] (0 stays allowed where it was)."""
    for name, flag in _FLAGS.items():
        x = getattr(args, name, None)
        if x is None or x == 0 or math.isinf(x):
            continue  # 0 and inf were admitted (or refused) by the argument's own type
        if not SCALE_LO <= abs(x) <= SCALE_HI:
            raise InputError(flag, x, f"magnitude must be 0 or within [{SCALE_LO:g}, {SCALE_HI:g}] (SI): beyond it "
                                      "the model's products over- or underflow a double")
    for name, _ in _EXPONENTS:
        x = getattr(args, name, None)
        if x is not None and x > EXPONENT_MAX:
            raise InputError(f"--{name}", x, f"must be within [0, {EXPONENT_MAX:g}]: fluidities raised to a higher "
                                              "power leave double range")
    if getattr(args, "model", "simple") == "general" and args.lam == args.nu == 0:
        raise InputError("--nu", args.nu, "must be > 0 when --lam is 0: nu = lambda = 0 makes df/dt vanish "
                                          "identically (no steady state to find, every fluidity stays put)")


def _derived(quantity: str, x: float, inputs: dict) -> float:
    """Refuse unless the derived ``quantity`` (value ``x``) is finite within [DERIVED_LO, DERIVED_HI] (or 0).

    The refusal names the input of ``inputs`` (flag -> value) farthest from 1
    in magnitude, the one that pushed ``quantity`` out of range.
    """
    if math.isfinite(x) and (x == 0 or DERIVED_LO <= abs(x) <= DERIVED_HI):
        return x
    flag = max(inputs, key=lambda k: abs(math.log10(abs(inputs[k]))) if inputs[k] else 0.0)
    others = ", ".join(f"{k} {v:g}" for k, v in inputs.items() if k != flag)
    raise InputError(flag, inputs[flag], f"with {others} gives {quantity} = {x:.3g}, outside "
                                         f"[{DERIVED_LO:g}, {DERIVED_HI:g}] where double arithmetic is safe; "
                                         f"allowed: inputs that keep {quantity} in that range")


def _ratio(x: float, y: float) -> float:
    """x / y, inf where the quotient overflows a double (Python raises instead)."""
    try:
        return x / y
    except (OverflowError, ZeroDivisionError):
        return math.inf


def _model_scales(args) -> tuple[float, float]:
    """Check the model's own scales in the engine's arithmetic; return (sigma_D in Pa, k = r/G^2 in 1/Pa^2)."""
    G, a, r = args.G, args.a, args.r
    inputs = {"--G": G, "--a": a, "--r": r}
    _derived("G^2 (Pa^2)", G * G, {"--G": G})
    k = _derived("k = r/G^2 (1/Pa^2)", _ratio(r, G * G), inputs)
    sigma_D = _derived("sigma_D = G sqrt(a/r) (Pa)", G * math.sqrt(_ratio(a, r)), inputs)
    return sigma_D, k


def _modulation_scales(args, mod, sigma_D: float, extra: dict | None = None) -> float:
    """Check the modulation against the threshold; return its RMS stress rate, Pa/s."""
    from ..fluidity import stress

    inputs = {"--delta": args.delta, "--freq": args.freq, **(extra or {})}
    sigma_dot = _derived("the RMS stress rate (Pa/s)", stress.rms_rate(mod), inputs)
    _derived("the period (s)", mod.period, {"--freq": args.freq})
    _derived("delta/sigma_D", _ratio(args.delta, sigma_D), {"--delta": args.delta, **(extra or {})})
    _derived("sigma0/sigma_D", _ratio(args.sigma0, sigma_D), {"--sigma0": args.sigma0, **(extra or {})})
    _derived("sigma_dot/sigma_D (1/s)", _ratio(sigma_dot, sigma_D), {**inputs, "--sigma0": args.sigma0})
    return sigma_dot


def _probe(args, model, mod, steps: int, ramp: tuple | None = None) -> None:
    """Run the simple model's Magnus steps over one modulation period (and the ramp); refuse non-finite ones.

    The cheapest faithful test of "does the arithmetic over- or underflow":
    the very products the run will form, on ``steps`` steps.  The refusal
    names the model or modulation input farthest from 1 in magnitude.
    """
    import numpy as np

    from ..fluidity.models import as_simple
    from ..fluidity.riccati import magnus_steps, prefix_products

    simple = as_simple(model)
    if simple is None:
        return  # LSODA in ln f has no fixed-size products to probe; its failures are RunErrors
    pieces = [(mod, np.linspace(0.0, mod.period, steps + 1))]
    if ramp is not None:
        pieces.append((ramp[0], np.linspace(0.0, ramp[1], 17)))
    try:
        # an overflow in a branch np.where then discards is harmless: judge the propagators, not the warnings
        with np.errstate(all="ignore"):
            for hist, nodes in pieces:
                P = prefix_products(magnus_steps(simple, hist, nodes))
                if not np.all(np.isfinite(P)):
                    raise FloatingPointError("non-finite step propagator")
    except (FloatingPointError, OverflowError, ZeroDivisionError) as exc:
        inputs = {f: getattr(args, n) for n, f in _FLAGS.items() if n in ("G", "a", "r", "sigma0", "delta", "freq")}
        if ramp is not None:
            inputs["--ramp-rate"] = args.ramp_rate
        flag = max(inputs, key=lambda k: abs(math.log10(abs(inputs[k]))) if inputs[k] else 0.0)
        raise InputError(flag, inputs[flag], f"makes the model's step propagators over- or underflow ({exc}); "
                                             "allowed: inputs whose products stay within double range (bring the "
                                             "farthest from 1 closer to it)") from None


def _peak_stress(mod) -> float:
    """Largest |sigma| of the modulation over a period, Pa (an upper bound for band noise)."""
    from ..fluidity.steady import peak_stress

    return peak_stress(mod)


#: the units of what predict, steady and simulate print (a name not here is dimensionless)
UNITS = {"f_star": "1/s", "eta": "Pa s", "gamma_dot_inf": "1/s", "sigma_dot": "Pa/s", "f_mean": "1/s",
         "gamma_dot_mean": "1/s", "f_period_start": "1/s", "wall_time_s": "s", "t_end": "s", "blowup_time": "s"}


def _emit(args, payload: dict) -> None:
    """``payload`` as JSON (``--json``) or as one ``name  value unit`` line each; a missing value says why."""
    if args.json:
        output.emit_json(payload)
        return
    for k, v in payload.items():
        if k == "units":
            continue
        unit = f" {UNITS[k]}" if k in UNITS else ""
        if v is None:
            text = "none (flow regime: no steady drift)" if payload.get("regime") == "flow" else "none"
        else:
            text = (f"{v:.6g}" if isinstance(v, float) else f"{v}") + unit
        sys.stdout.write(f"{k:>20s}  {text}\n")


def _predict(args) -> int:
    from ..fluidity import theory

    if args.sigma_d <= 0:
        raise InputError("--sigma-d", args.sigma_d, "must be > 0")
    _check_scales(args)
    mod = _modulation(args)
    sigma_dot = _modulation_scales(args, mod, args.sigma_d, {"--sigma-d": args.sigma_d})
    pred = theory.predict(args.G, args.sigma_d, args.sigma0, sigma_dot)
    inputs = {"--G": args.G, "--sigma-d": args.sigma_d, "--delta": args.delta, "--freq": args.freq}
    for name in ("f_star", "eta", "gamma_dot_inf"):
        x = getattr(pred, name)
        if x is not None:
            _derived(name, x, inputs if name != "gamma_dot_inf" else {**inputs, "--sigma0": args.sigma0})
    _emit(args, pred.as_dict())
    return 0


def _steady(args) -> int:
    import numpy as np

    from ..fluidity.steady import contraction_estimate, fixed_point_uncertainty, steady_state

    _check_scales(args)
    model = _model(args)
    sigma_D, _ = _model_scales(args)
    mod = _modulation(args)
    sigma_dot = _modulation_scales(args, mod, sigma_D, {"--G": args.G, "--a": args.a, "--r": args.r})
    if args.model == "simple" and abs(args.sigma0) < sigma_D:
        # refused before any work where the leading order already says the fixed point is lost to rounding;
        # steady_state checks the exact multiplier again (RunError) for what this estimate misses
        est = contraction_estimate(args.a, sigma_D, args.sigma0, sigma_dot, mod.period)
        rounding = fixed_point_uncertainty(est)
        if rounding > FIXED_POINT_RTOL:
            raise InputError("--delta", args.delta,
                             f"with --sigma0 {args.sigma0:g} (sigma0/sigma_D = {args.sigma0 / sigma_D:.6g}) the period "
                             f"map contracts by only ~{est:.3g} a period, so its fixed point is lost to rounding "
                             f"(uncertain by {rounding:.2g}); allowed: delta, sigma0 and a for which it contracts by "
                             f">= {math.sqrt(_EPS / FIXED_POINT_RTOL):.2g} (a larger delta, sigma0 farther from "
                             "sigma_D)")
    _probe(args, model, mod, 64)
    t0 = time.perf_counter()
    # float warnings would break the one-line contract; what they warn of is checked on the results below
    with np.errstate(all="ignore"):
        st = steady_state(model, mod, f0=args.f0, tol=args.tol)
    out = st.as_dict()
    for name in ("f_mean", "gamma_dot_mean", "eta", "f_period_start"):
        if out[name] is not None and not math.isfinite(out[name]):
            raise RunError(f"the steady state's {name} came out non-finite ({out[name]})")
    out["wall_time_s"] = time.perf_counter() - t0
    _emit(args, out)
    return 0


_NAMES = {"time": "time", "sigma": "stress", "f": "fluidity", "gamma": "strain", "gamma_dot": "strain rate"}


def _first_non_finite(rows: dict) -> tuple[int, str] | None:
    """(index, column) of the first sample with a non-finite value, or None; strain is named first at a tie."""
    import numpy as np

    first = None
    for col in ("gamma", "gamma_dot", "f", "sigma", "time"):
        bad = np.flatnonzero(~np.isfinite(np.asarray(rows[col], dtype=float)))
        if bad.size and (first is None or bad[0] < first[0]):
            first = (int(bad[0]), col)
    return first


def _simulation_plan(args, mod, hist, t_end: float, columns: int) -> None:
    """Refuse a simulation whose integration nodes or memory exceed the limits, before anything is allocated.

    Memory: the output times (8 B a sample, plus a 1 B mask and an 8 B copy
    while a chunk is cut), one chunk's trajectory (``columns`` x 8 B a sample,
    twice: the integrator's arrays and the writer's copies) and one chunk's
    integration nodes (:data:`NODE_BYTES` each).  A chunk holds
    :data:`~vane_dem.fluidity.simulate.CHUNK_NODES` nodes, or the nodes between
    two output samples where those are farther apart, plus its samples.
    """
    from ..fluidity.simulate import CHUNK_NODES, _shortest_period

    period = _shortest_period(hist)
    max_step = period / args.steps_per_period
    n_samples = args.samples
    total_nodes = t_end / max_step + n_samples
    gap_nodes = (t_end / (n_samples - 1)) / max_step
    span = CHUNK_NODES * max_step
    chunk_samples = min(n_samples, n_samples * span / t_end + 1)
    chunk_nodes = min(total_nodes, max(CHUNK_NODES, gap_nodes) + chunk_samples)
    need = n_samples * 17 + chunk_samples * columns * 8 * 2 + chunk_nodes * NODE_BYTES
    limit = _memory_limit()
    if need > limit:
        flag, value = ("--samples", n_samples) if n_samples * 17 + chunk_samples * columns * 16 > limit / 2 else \
            ("--periods", args.periods)
        raise InputError(flag, value, f"would need about {need / 1024**3:.3g} GiB ({n_samples} samples x {columns} "
                                      f"columns x 8 B, and {chunk_nodes:.3g} integration nodes x {NODE_BYTES} B in "
                                      f"one chunk); allowed: at most {limit / 1024**3:.3g} GiB (fewer --samples, "
                                      "fewer --periods, or more samples between far-apart ones)")
    if not total_nodes <= MAX_NODES:
        raise InputError("--periods", args.periods,
                         f"with --t-w {args.t_w:g}, --ramp-rate {args.ramp_rate:g} and --steps-per-period "
                         f"{args.steps_per_period} needs {total_nodes:.3g} integration nodes; allowed: at most "
                         f"{MAX_NODES:.0e} (about 7 hours of integration)")


def _simulate(args) -> int:
    import numpy as np

    from ..fluidity import stress
    from ..fluidity.simulate import simulate

    _check_scales(args)
    model = _model(args)
    sigma_D, k = _model_scales(args)
    mod = _modulation(args)
    _modulation_scales(args, mod, sigma_D, {"--G": args.G, "--a": args.a, "--r": args.r})
    hist = stress.letter_protocol(args.ramp_rate, args.sigma0, args.t_w, mod)
    t_mod = args.periods * mod.period
    t_end = float(hist.starts[-1]) + t_mod
    _derived("t_end (s)", t_end, {"--periods": args.periods, "--freq": args.freq, "--t-w": args.t_w or 1.0,
                                   "--ramp-rate": args.ramp_rate if math.isfinite(args.ramp_rate) else 1.0})
    # the fluidity the model reaches: the start value, and what a fast ramp pumps in (r rate |sigma0| / G^2)
    _derived("f0 x period", args.f0 * mod.period, {"--f0": args.f0, "--freq": args.freq})
    if math.isfinite(args.ramp_rate) and args.sigma0 != 0:
        _derived("the ramp's fluidity k rate |sigma0| (1/s)", k * args.ramp_rate * abs(args.sigma0),
                 {"--ramp-rate": args.ramp_rate, "--sigma0": args.sigma0, "--G": args.G, "--r": args.r})
    columns = {"time": "s", "sigma": "Pa", "f": "1/s", "gamma": "1", "gamma_dot": "1/s"}
    _simulation_plan(args, mod, hist, t_end, len(columns))
    ramp = hist.pieces[0] if len(hist.pieces) > 1 and isinstance(hist.pieces[0][0], stress.Ramp) else None
    _probe(args, model, mod, args.steps_per_period, ramp)
    overwrite = args.overwrite or _failed_record(args.out)
    if Path(args.out).exists() and not overwrite:
        raise InputError("--out", args.out, "exists already; pass --overwrite or choose another path")
    try:
        storage.check_writable(args.out)
    except OSError as exc:
        raise InputError("--out", args.out, f"cannot be written ({exc})") from None
    meta = {
        "model": model.params(),
        "protocol": {"ramp_rate": args.ramp_rate if math.isfinite(args.ramp_rate) else "inf", "sigma0": args.sigma0,
                     "t_w": args.t_w, "waveform": args.waveform, "delta": args.delta, "freq": args.freq,
                     "periods": args.periods, "f0": args.f0, "seed": getattr(args, "seed", 0)},
        "units": columns,
        "provenance": provenance.collect(),
    }
    # the fluidity cannot diverge while |sigma| < sigma_D (both models age there): a divergence reported
    # under such a protocol is the arithmetic failing, not the material flowing
    bounded = _peak_stress(mod) < sigma_D
    blowup = None
    with storage.RecordWriter(args.out, kind="fluidity_simulation", columns=columns, meta=meta,
                              overwrite=overwrite) as w, np.errstate(all="ignore"):
        # float warnings would break the one-line contract; every chunk is checked for non-finite values instead
        for tr in simulate(model, hist, t_end, args.f0, samples=args.samples, steps_per_period=args.steps_per_period):
            rows = {"time": tr.t, "sigma": tr.sigma, "f": tr.f, "gamma": tr.gamma, "gamma_dot": tr.gamma_dot}
            bad = _first_non_finite(rows)
            if bad is not None:
                i, col = bad
                w.append({c: v[:i] for c, v in rows.items()})
                # leaving the block on this error marks the record "failed: <this message>"
                raise RunError(f"non-finite {_NAMES[col]} at t = {float(tr.t[i]):.6g} s (the model's arithmetic "
                               f"overflowed); {w.n} finite samples kept in {args.out}")
            w.append(rows)
            blowup = tr.blowup_time
            if blowup is not None and bounded:
                raise RunError(f"the integrator reported a divergence at t = {blowup:.6g} s although |sigma| stays "
                               f"below sigma_D = {sigma_D:.6g} Pa, where the fluidity cannot diverge: the model's "
                               f"arithmetic over- or underflowed; {w.n} samples kept in {args.out}")
        status = "complete" if blowup is None else f"complete: fluidity diverged at t = {blowup:.6g} s"
        w.set_status(status)
    if args.json:
        _emit(args, {"out": str(args.out), "samples": w.n, "t_end": t_end, "status": status,
                     "blowup_time": blowup, "units": {"t_end": "s", "blowup_time": "s"}})
    else:
        sys.stdout.write(f"{status}: {w.n} samples to t = {t_end:.6g} s written to {args.out}\n")
    return 0


def _failed_record(path: str) -> bool:
    """True for an existing simulation record marked failed: it holds nothing worth keeping, a rerun replaces it."""
    if not Path(path).is_file():
        return False
    try:
        rec = storage.read_record(path)
    except (OSError, ValueError, KeyError):
        return False
    return rec.kind == "fluidity_simulation" and rec.outcome.failed


def register(sub) -> None:
    """Add ``theory`` and its sub-commands to the CLI."""
    theory = sub.add_parser("theory", help="the fluidity model: predictions, steady states, trajectories")
    tsub = theory.add_subparsers(dest="theory_command", metavar="SUBCOMMAND", parser_class=type(theory))
    tsub.required = True

    p = tsub.add_parser("predict", help="leading-order secular-drift prediction (closed form)")
    p.add_argument("--G", type=POSITIVE, required=True, help="shear modulus, Pa")
    p.add_argument("--sigma-d", type=POSITIVE, required=True, help="dynamical threshold sigma_D, Pa")
    _add_modulation(p, ("sine", "triangle", "flatband"))
    p.add_argument("--json", action="store_true", help="print JSON instead of one line per quantity")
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
    p.add_argument("--out", required=True, metavar="RUN.h5", help="HDF5 file to write")
    p.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    p.set_defaults(func=_simulate)
