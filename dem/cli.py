"""The ``dem`` command line.

    dem mc excluded-volume --lw X [--samples N] [--seed S] [--W 14] [--D 1]
    dem mc pack --lw X [--seed S] [--height H] [--particles N] [--walls] --out DIR
    dem mc sweep --lw 0:1.3:0.036 [--replicas K] [--jobs J] --out DIR

Shapes (excluded-volume, pack, sweep): ``--shape u`` (the default), ``z``,
``bent --angle DEG``, ``c --arc-angle DEG [--arc-segments K]``; and, for
excluded-volume and pack, ``polyline --vertices "x,y;x,y;..."`` (units of D).

Bad input gets a one-line error naming the parameter, and exit status 2.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from . import __version__
from .cli_args import COUNT, SAMPLES, SEED, add_family, run_guarded


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message and exit status 2."""

    def error(self, message):  # noqa: D401
        self.exit(2, f"{self.prog}: error: {message}\n")


def _out_dir(text: str) -> str:
    """An argparse type: an output directory; the empty path (which would mean the current
    directory) is refused."""
    if not text:
        raise argparse.ArgumentTypeError(f"must be a non-empty directory path, got {text!r}")
    return text


def _add_shape(p):
    p.add_argument("--lw", type=float, default=None,
                   help="arm length over backbone width l/w, in 0 or [1e-6, 1.3] (required, except for --shape polyline)")
    p.add_argument("--D", type=float, default=1.0, help="rod diameter (the length unit; default 1), in [1e-6, 1000]")
    p.add_argument("--W", type=float, default=14.0, help="backbone length between arm centre lines, in (2 D, 1000 D] (default 14 D)")
    add_family(p, polyline=True)


def _shape(args):
    """The particle the arguments describe (the u unless --shape says otherwise)."""
    from .geometry import make_shape

    return make_shape(args.shape, lw=args.lw, D=args.D, W=args.W, angle=args.angle, arc_angle=args.arc_angle,
                      arc_segments=args.arc_segments, vertices=args.vertices)


def _shape_record(shape) -> dict:
    """What describes a shape other than the u in the outputs."""
    return {"name": shape.name, **shape.params, "D": shape.D, "v_p": shape.volume,
            "internal_area": shape.internal_area, "entangling_area": shape.entangling_area()}


def _add_packing(p):
    g = p.add_argument_group("packing algorithm (defaults: the paper's, as written)")
    g.add_argument("--height", type=float, default=None, help="insertion box height, at most 1000 D (default 52 D)")
    g.add_argument("--lx", type=float, default=None, help="box side along x, at most 1000 D (default 52 D); lx ly height <= 1e7 D^3")
    g.add_argument("--ly", type=float, default=None, help="box side along y, at most 1000 D (default 52 D)")
    g.add_argument("--walls", action="store_true", help="hard lateral walls instead of periodic boundaries")
    g.add_argument("--max-fail", type=int, default=10_000, help="consecutive failed insertions ending step (i)")
    g.add_argument("--rotate", type=float, default=0.0,
                   help="variant: max rotation per move in radians (default 0: translations only)")
    g.add_argument("--block", type=int, default=50, help="steady state: block length in sweeps (default 50)")
    g.add_argument("--tol", type=float, default=0.01,
                   help="steady state: largest drop of the block-mean COM height, in D (default 0.01)")
    g.add_argument("--max-sweeps", type=int, default=200_000, help="hard limit on step (ii) sweeps")
    g.add_argument("--skin", type=float, default=None, help="neighbour-list skin in D (speed only; default 1 D, "
                                                             "more when rotating)")


def _packing_options(args) -> dict:
    opts = {
        "lx": args.lx, "ly": args.ly, "height": args.height, "periodic": not args.walls,
        "max_fail": args.max_fail, "rotate": args.rotate, "block": args.block, "tol": args.tol,
        "max_sweeps": args.max_sweeps,
    }
    if args.skin is not None:
        opts["skin"] = args.skin
    return {k: v for k, v in opts.items() if v is not None}


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="dem", description="Entangled granular media: Monte Carlo packings of u-particles.")
    parser.add_argument("--version", action="version", version=f"dem {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    mc = sub.add_parser("mc", help="Monte Carlo study of u-particles")
    mcs = mc.add_subparsers(dest="mc_command", required=True, parser_class=_Parser)

    ev = mcs.add_parser("excluded-volume", help="Monte Carlo excluded volume; prints one JSON object")
    _add_shape(ev)
    ev.add_argument("--samples", type=SAMPLES, default=2_000_000, help="random pairs to test (default 2e6)")
    ev.add_argument("--seed", type=SEED, default=0, help="random seed (default 0)")

    pk = mcs.add_parser("pack", help="one packing by the paper's two-step algorithm, with entanglements")
    _add_shape(pk)
    pk.add_argument("--seed", type=SEED, default=0, help="random seed (default 0)")
    pk.add_argument("--particles", type=COUNT, default=None, help="cap on the number of particles (default: saturate)")
    pk.add_argument("--out", type=_out_dir, required=True, help="output directory")
    _add_packing(pk)

    sw = mcs.add_parser("sweep", help="excluded volume, packings and theory fits over a range of l/w")
    sw.add_argument("--lw", default="0:1.3:0.036", help="START:STOP:STEP or a comma list: 1 to 10,000 distinct values in 0 or [1e-6, 1.3] "
                                          "(default 0:1.3:0.036)")
    sw.add_argument("--D", type=float, default=1.0, help="rod diameter (default 1), in [1e-6, 1000]")
    sw.add_argument("--W", type=float, default=14.0, help="backbone length, in (2 D, 1000 D] (default 14 D)")
    add_family(sw, polyline=False)
    sw.add_argument("--replicas", type=COUNT, default=3, help="packings per l/w (default 3)")
    sw.add_argument("--samples", type=SAMPLES, default=2_000_000, help="excluded-volume samples per l/w (default 2e6)")
    sw.add_argument("--seed", type=SEED, default=0, help="random seed of the whole sweep (default 0)")
    sw.add_argument("--jobs", type=COUNT, default=None, help="worker processes (default: one per core)")
    sw.add_argument("--particles", type=COUNT, default=None, help="cap on particles per packing")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    sw.add_argument("--out", type=_out_dir, required=True, help="output directory (resumable)")
    _add_packing(sw)
    from .campaign_cli import add_parser as _add_campaign
    from .column_cli import add_parser as _add_column

    _add_column(sub)
    _add_campaign(sub)

    va = mcs.add_parser("variants", help="phi_f and <N> under each documented interpretation of the algorithm")
    va.add_argument("--lw", default="0.144,0.34,0.72", help="l/w values, as for sweep (default 0.144,0.34,0.72)")
    va.add_argument("--replicas", type=COUNT, default=2, help="packings per variant and l/w (default 2)")
    va.add_argument("--seed", type=SEED, default=0, help="random seed (default 0)")
    va.add_argument("--jobs", type=COUNT, default=None, help="worker processes (default: one per core)")
    va.add_argument("--no-progress", action="store_true", help="no progress bar")
    va.add_argument("--out", type=_out_dir, required=True, help="output directory (resumable)")
    return parser


def _cmd_variants(args) -> int:
    from .sweep import parse_lw
    from .variants import run_variants

    table = run_variants(args.out, parse_lw(args.lw, "--lw"), args.replicas, args.seed, args.jobs, not args.no_progress)
    from .variants import markdown_table

    print(markdown_table(table))
    return 0


def _cmd_excluded_volume(args) -> int:
    from .excluded_volume import ExcludedVolume, warm_up

    shape = _shape(args)
    compile_s = warm_up()
    ev = ExcludedVolume(shape).compute(samples=args.samples, seed=args.seed)
    record = {
        "lw": args.lw, "D": args.D, "W": shape.params.get("W"), "L": shape.params.get("l"), "v_p": shape.volume,
        "v_e": ev.v_e, "v_e_stderr": ev.v_e_stderr, "samples": ev.samples, "seconds": ev.seconds,
        "compile_seconds": compile_s, "seed": args.seed, "version": __version__,
    }
    if shape.name != "u":
        record = {"shape": shape.name, **record, "shape_params": _shape_record(shape)}
    print(json.dumps(record))
    return 0


def _cmd_pack(args) -> int:
    from . import io
    from .errors import InputError
    from .packing import Packing
    from .study import pack_study, write_pack

    shape = _shape(args)
    opts = _packing_options(args)
    if args.particles is not None:
        opts["n_cap"] = args.particles
    Packing(shape, **opts)  # validate everything before touching the disk
    if (Path(args.out) / "summary.json").exists():  # a finished packing is a result: never overwritten
        raise InputError(f"--out {args.out} already holds a packing (summary.json); choose another directory, "
                         f"or remove that one to pack again")
    out = io.ensure_writable_dir(args.out)
    t0 = time.perf_counter()
    res = pack_study(shape, seed=args.seed, **opts)
    res["summary"]["compile_seconds"] = max(0.0, time.perf_counter() - t0 - res["summary"]["seconds"])
    if shape.name != "u":
        res["summary"]["shape"] = _shape_record(shape)
    write_pack(out, res)
    s = res["summary"]
    print(f"{s['n_particles']} particles, phi_f = {s['phi_f']:.4f}, phi_bulk = {s['phi_bulk']:.4f}, "
          f"<N> = {s['N_mean']:.3f}; {s['trial_moves']} trial moves in {s['seconds']:.2f} s -> {out}")
    return 0


def _cmd_sweep(args) -> int:
    from .geometry import family_shape, shape_spec
    from .packing import Packing
    from .sweep import SweepSpec, parse_lw, run_sweep

    lws = parse_lw(args.lw, "--lw")
    opts = _packing_options(args)
    if args.particles is not None:
        opts["n_cap"] = args.particles
    family = shape_spec(args.shape, angle=args.angle, arc_angle=args.arc_angle, arc_segments=args.arc_segments)
    for lw in lws:  # validate every point before starting
        Packing(family_shape(lw, args.D, args.W, family), **opts)
    spec = SweepSpec(lws=lws, replicas=args.replicas, samples=args.samples, seed=args.seed, D=args.D, W=args.W,
                     packing=opts, shape=family)
    res = run_sweep(spec, args.out, jobs=args.jobs, progress=not args.no_progress)
    f = res["fits"]
    parts = []
    if "C" in f:
        parts.append(f"C = {f['C']['value']:.3f} [{f['C']['ci_low']:.3f}, {f['C']['ci_high']:.3f}] (paper 8.74 ± 0.04)")
    if "alpha" in f:
        parts.append(f"alpha = {f['alpha']['value']:.3f} [{f['alpha']['ci_low']:.3f}, {f['alpha']['ci_high']:.3f}]"
                     " (paper 2.648 ± 0.108)")
    for k in ("peak_lw_theory", "peak_lw_measured"):
        if k in f and f[k]["value"] is not None:
            se = f[k]["stderr"]
            parts.append(f"{k} = {f[k]['value']:.3f}" + (f" ± {se:.3f}" if se is not None else "") + " (paper 0.340 ± 0.015)")
    t = res["timing"]
    print("\n".join(parts + [f"{t['tasks_run']} tasks run, {t['tasks_reused']} reused, "
                             f"{t['wall_seconds']:.1f} s on {t['jobs']} workers -> {args.out}"]))
    return 0


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return run_guarded(lambda: _dispatch(args), "dem")


def _dispatch(args) -> int:
    if args.command == "campaign":
        from .campaign_cli import run as _run_campaign

        return _run_campaign(args)
    if args.command == "column":
        from .column_cli import run as _run_column

        return _run_column(args)
    if args.command == "mc":
        return {"excluded-volume": _cmd_excluded_volume, "pack": _cmd_pack, "sweep": _cmd_sweep,
                "variants": _cmd_variants}[args.mc_command](args)
    return 2


if __name__ == "__main__":
    sys.exit(main())
