"""`fissure ldem ...`: single LDEM specimens (tension, bending, compression) and size sweeps
(Kosteski et al. 2024 Sec. 5-6). Heavy imports happen inside the handlers."""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

from fissure.app.errors import RunFailed, UserError

TESTS = ("tension", "bending", "compression")
BEAMS = ("small", "medium", "large")
MODULE_MM = 5.0  # the lattice module (sim.ldem.material.LdemMaterial.L)


def _positive(kind=float):
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: expected a positive number") from None
        if not value > 0 or (kind is float and not math.isfinite(value)):
            raise argparse.ArgumentTypeError(f"{text!r}: expected a positive number")
        return value

    parse.__name__ = kind.__name__
    return parse


def _nonneg(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number >= 0") from None
    if not (value >= 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number >= 0")
    return value


def _post_peak(text):
    if text == "drop":
        return None
    if text == "default":
        return text
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected 'drop', 'default' or a factor > 1") from None
    if not (value > 1 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r}: expected 'drop', 'default' or a factor > 1")
    return value


def _seed(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer >= 0") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer >= 0")
    return value


def _common(p) -> None:
    p.add_argument("--lc", type=_nonneg, default=1.5, metavar="MM",
                   help="correlation length of the G_f field [mm] (below the 5 mm module: independent bars; default 1.5)")
    p.add_argument("--seed", type=_seed, default=1, help="random-field seed (a sweep uses seed + k for field k)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--force", action="store_true", help="replace an earlier result in --out")
    p.add_argument("--bc", choices=("constrained", "free"), default="constrained",
                   help="compression platens: hold x, z of the loaded faces or leave them free")
    p.add_argument("--top-x", choices=("free", "held"), default="free",
                   help="tension: x of the pulled face free (default) or held like the fixed face")
    p.add_argument("--rate", type=_positive(), default=None, metavar="PER_S",
                   help="nominal strain rate [1/s] (tension 0.1 as Kosteski et al. 2024; bending 0.1 at the fibre; compression 1)")
    p.add_argument("--damping", type=_nonneg, default=None, metavar="D_F", help="mass-proportional damping D_f [1/s]")
    p.add_argument("--dt-safety", type=_positive(), default=None, metavar="F", help="time step / critical step (default 0.9)")
    p.add_argument("--boundary-area", choices=("full", "continuum"), default="full",
                   help="face bars with their eq. 10 area (full, default) or halved/quartered (continuum)")
    p.add_argument("--mass-rule", choices=("paper", "volume", "bars"), default="paper", help="lumped-mass rule")
    p.add_argument("--field-method", choices=("auto", "independent", "fft", "spectral", "poles"), default="auto",
                   help="random-field generator (auto: independent below the module size, else fft; poles: "
                        "Weibull values on a grid spaced Lc, interpolated trilinearly, Lc >= 1.5 mm)")
    p.add_argument("--post-peak", type=_post_peak, default="default", metavar="F|drop|default",
                   help="stop after the peak at F times its strain, or 'drop': only once the load is under 2%% of "
                        "the peak, which gives eps_c / phi_c (default: bending 3, compression 4, tension drop)")
    p.add_argument("--arch", choices=("cpu", "gpu", "auto"), default="cpu")
    p.add_argument("--threads", type=_positive(int), default=None, help="CPU threads (default: all)")
    p.add_argument("--precision", choices=("f32", "f64"), default="f32")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--max-memory", default=None,
                   help="refuse a lattice that would need more memory than this, e.g. 8G (default: what is free)")


def register(subparsers) -> None:
    ldem = subparsers.add_parser("ldem", help="lattice discrete element method: rock size-effect tests (Kosteski et al. 2024)",
                                 description="LDEM tests of Kosteski et al. 2024: one specimen, or a size sweep with fractal exponents.")
    sub = ldem.add_subparsers(dest="ldem_command", metavar="TEST", parser_class=type(ldem))
    sub.required = True
    for test in TESTS:
        p = sub.add_parser(test, help=f"one {test} specimen: curve, summary.json, picture of damaged bars")
        size_help = "beam: small, medium or large (Kosteski et al. 2024 Table 4)" if test == "bending" else "specimen side b [mm]"
        p.add_argument("--size", required=True, help=size_help)
        _common(p)
        p.set_defaults(handler=_single, test=test)
    p = sub.add_parser("sweep", help="a size sweep: table, exponents, plots")
    p.add_argument("sweep_test", choices=TESTS, metavar="TEST", help="tension, bending or compression")
    p.add_argument("--sizes", nargs="+", default=None, help="sizes (mm; beams: small medium large); default: Kosteski et al.'s (2024)")
    p.add_argument("--fields", type=_positive(int), default=4, help="random fields per size (default 4)")
    p.add_argument("--workers", type=_positive(int), default=1, help="specimens in parallel processes")
    p.add_argument("--ray", default=None, metavar="ADDRESS",
                   help="run the specimens as Ray tasks, --workers at once: 'local' starts a Ray instance here, "
                        "else a cluster's address (needs pip install 'fissure[ray]')")
    _common(p)
    p.set_defaults(handler=_sweep)


def _size(test: str, text: str) -> str:
    if test == "bending":
        if text not in BEAMS:
            raise UserError(f"--size {text}: expected one of {', '.join(BEAMS)}")
        return text
    try:
        mm = float(text)
    except ValueError:
        raise UserError(f"--size {text}: expected a side in mm") from None
    if not (mm > 0 and math.isfinite(mm)) or abs(mm / 5.0 - round(mm / 5.0)) > 1e-9:
        raise UserError(f"--size {text}: expected a positive multiple of the 5 mm module")
    if mm / 5.0 > 600:
        raise UserError(f"--size {text}: more than 600 modules per side is beyond this machine")
    return f"{mm:g}"


def _spec(args, test: str, size: str, seed: int):
    from fissure.app.ldem.study import SpecimenSpec

    if args.dt_safety is not None and args.dt_safety > 1:
        raise UserError(f"--dt-safety {args.dt_safety}: expected a fraction of the critical step, <= 1")
    if args.field_method == "poles":
        from fissure.sim.model.random_field import POLES_MIN_LC

        if not args.lc >= POLES_MIN_LC * MODULE_MM:
            raise UserError(f"--lc {args.lc:g}: --field-method poles needs a pole spacing of at least "
                            f"{POLES_MIN_LC:g} of the {MODULE_MM:g} mm module ({POLES_MIN_LC * MODULE_MM:g} mm)")
    return SpecimenSpec(test=test, size=size, lc_mm=args.lc, seed=seed, platens=args.bc,
                        boundary_area=args.boundary_area, mass_rule=args.mass_rule, field_method=args.field_method,
                        strain_rate=args.rate, damping=args.damping, dt_safety=args.dt_safety, top_x=args.top_x,
                        post_peak=args.post_peak)


RESULT_FILES = ("summary.json", "sweep.json")  # what an earlier `fissure ldem` left in a folder


def _check_out(path: str, force: bool) -> None:
    """One line (UserError) before the simulation if its results could not be written to `path`,
    or would replace an earlier result there without --force."""
    from fissure.app.run.outputs import check_output_folder

    out = Path(path)
    check_output_folder(out)
    earlier = [name for name in RESULT_FILES if (out / name).exists()]
    if earlier and not force:
        raise UserError(f"--out {path} holds an earlier result ({earlier[0]}); --force replaces it, or choose "
                        f"another --out")


def _check_memory(args, test: str, size: str, specimens: int = 1) -> None:
    """One line (UserError) before the lattice is built if `specimens` of it at once need more
    memory than --max-memory, else than the machine has free."""
    from fissure.app.run.guards import check_lattice_memory, parse_memory
    from fissure.sim.ldem.rigs import rig_modules

    limit = parse_memory(args.max_memory) if args.max_memory is not None else None
    check_lattice_memory(f"--size {size}", rig_modules(test, size), specimens, limit)


def _write(write, path: str, *args) -> None:
    """Write the results; a failure now (a full disk) is one line, exit 1."""
    try:
        write(path, *args)
    except OSError as err:
        raise RunFailed(f"cannot write {err.filename or path} ({err.strerror or err}); the results are lost") from None


def _init(args):
    from fissure.app.runtime import init_taichi

    return init_taichi(args.arch, args.threads, args.precision)


def _single(args) -> int:
    from fissure.app.ldem.study import run_one, write_single
    from fissure.sim.errors import BlowUp, SimInputError

    size = _size(args.test, args.size)
    spec = _spec(args, args.test, size, args.seed)
    _check_memory(args, args.test, size)
    _check_out(args.out, args.force)
    _init(args)
    last = [0.0]

    def progress(state):
        now = time.perf_counter()
        if not args.quiet and now - last[0] > 2.0:
            last[0] = now
            print(f"ldem {args.test} {size}: step {state['steps']}, strain {state['nominal'] * 1e6:.0f} um/m, "
                  f"stress {state['stress'] / 1e6:.2f} MPa (peak {state['peak_stress'] / 1e6:.2f})", file=sys.stderr)

    try:
        result = run_one(spec, progress, keep_state=True)
    except SimInputError as err:
        raise UserError(str(err)) from None
    except BlowUp as err:
        raise RunFailed(str(err)) from None
    _write(write_single, args.out, result)
    s = result["summary"]
    kin, unit = ("phi", "urad") if args.test == "bending" else ("eps", "um/m")
    print(f"{args.test} {size}: sigma_u {s['sigma_u_MPa']:.3f} MPa, {kin}_u {s['eps_u'] * 1e6:.0f} {unit}, "
          f"{kin}_c {(s['eps_c'] or math.nan) * 1e6:.0f} {unit}, E_K {s['EK_peak']:.3g}, E_S {s['ES_peak']:.4g}, "
          f"U_D {s['UD_peak']:.4g} N m/m^2; {s['steps']} steps in {s['wall_s']:.1f} s -> {args.out}")
    return 0


def _sweep(args) -> int:
    from fissure.app.ldem.study import run_sweep, summarise, sweep_specs, sweep_table_text, write_sweep
    from fissure.app.run.progress import Progress
    from fissure.sim.errors import BlowUp, SimInputError
    from fissure.sim.ldem.lattice import lattice_counts
    from fissure.sim.ldem.rigs import COMPRESSION_SIZES_MM, TENSION_SIZES_MM, rig_modules

    test = args.sweep_test
    defaults = {"tension": TENSION_SIZES_MM, "bending": BEAMS, "compression": COMPRESSION_SIZES_MM}[test]
    sizes = [_size(test, str(s)) for s in (args.sizes or defaults)]
    if len(set(sizes)) < 2:
        raise UserError(f"--sizes {' '.join(args.sizes or [])}: a sweep needs at least two different sizes")
    _check_out(args.out, args.force)
    base = _spec(args, test, sizes[0], args.seed)
    specs = sweep_specs(base, sizes, args.fields)
    cores = os.cpu_count() or 1
    workers = min(args.workers, len(specs))
    # the largest lattice, in every worker at once (each process builds its own)
    _check_memory(args, test, max(sizes, key=lambda s: lattice_counts(rig_modules(test, s))[1]), workers)
    threads = args.threads if args.threads else (max(1, cores // workers) if workers > 1 or args.ray else None)
    if args.ray is not None:
        from fissure.app import ray_tasks

        ray_tasks.require()  # (Ray missing is said before anything runs)
    elif workers == 1:
        _init(args)
    bar = Progress(len(specs), f"ldem sweep {test}", args.quiet)
    start = time.perf_counter()
    try:
        results = run_sweep(specs, workers, (args.arch, threads, args.precision),
                            lambda done, s: bar.update(done, f"b={s['size']} seed={s['seed']} "
                                                             f"sigma_u={s['sigma_u_MPa']:.2f} MPa {s['wall_s']:.0f}s"),
                            ray=args.ray)
    except SimInputError as err:
        raise UserError(str(err)) from None
    except BlowUp as err:
        raise RunFailed(str(err)) from None
    wall = time.perf_counter() - start
    summary = summarise(results, test)
    config = dict(test=test, sizes=sizes, fields=args.fields, lc_mm=args.lc, seed=args.seed,
                  seeds=[s.seed for s in specs[: args.fields]], platens=args.bc if test == "compression" else None,
                  workers=workers, threads_per_worker=threads, precision=args.precision, arch=args.arch, ray=args.ray,
                  boundary_area=args.boundary_area, mass_rule=args.mass_rule, field_method=args.field_method,
                  top_x=args.top_x if test == "tension" else None, strain_rate=results[0]["summary"]["strain_rate"], damping=results[0]["summary"]["damping"],
                  dt_safety=results[0]["summary"]["dt_safety"])
    _write(write_sweep, args.out, config, results, summary, wall)
    print(sweep_table_text(summary, test))
    print(f"{len(specs)} specimens in {wall:.1f} s ({workers} worker{'s' if workers > 1 else ''}) -> {args.out}")
    return 0
