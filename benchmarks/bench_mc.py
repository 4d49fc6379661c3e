"""Monte Carlo performance figures (printed, not asserted).

    python benchmarks/bench_mc.py            # kernels, one packing, NumPy ratio (u and a 5-segment polyline)
    python benchmarks/bench_mc.py --sweep    # also the full 37-point x 3-replica sweep
    python benchmarks/bench_mc.py --quick    # every figure on small runs (a check that the script runs)

The general case is a 5-segment polyline: the c of the u's rod length at
l/w = 0.34 (5 equal segments on a half circle, 23.5 D of centre line).  The
excluded-volume and packing kernels take any segments, so the u and the
polyline run the same code; the goals are >= 95 % of the u's figures for the
u itself and >= 40 % of them for the polyline.

Compile time is measured in a fresh process with an empty Numba cache, and
reported apart from run time; every rate below excludes it.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np


def cold_compile_seconds() -> float:
    """First-call time of every kernel in a fresh process with an empty cache."""
    code = (
        "import time; t=time.perf_counter();"
        "from dem.geometry import u_particle; from dem.study import pack_study;"
        "from dem.excluded_volume import ExcludedVolume;"
        "s=u_particle(0.34); ExcludedVolume(s).compute(10);"
        "pack_study(s, seed=0, lx=40., ly=40., height=20., max_fail=5, max_sweeps=2);"
        "from dem.geometry import z_particle;"  # the polygon entanglement kernel
        "pack_study(z_particle(0.34), seed=0, lx=40., ly=40., height=20., max_fail=5, max_sweeps=2);"
        "print(time.perf_counter()-t)"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", action="store_true", help="also time the full sweep (minutes)")
    ap.add_argument("--samples", type=int, default=10_000_000)
    ap.add_argument("--quick", action="store_true", help="small runs: checks the script, not figures")
    args = ap.parse_args(argv)
    if args.samples < 1:
        ap.error(f"--samples must be >= 1, got {args.samples}")
    samples = min(args.samples, 200_000) if args.quick else args.samples
    box = {"lx": 40.0, "ly": 40.0, "height": 24.0, "max_sweeps": 20} if args.quick else {}  # default: the 52 D cube

    from dem.excluded_volume import ExcludedVolume
    from dem.geometry import c_particle, u_particle
    from dem.mc import reference as ref
    from dem.packing import Packing
    from dem.study import pack_study

    if not args.quick:  # a fresh process with an empty cache compiles every kernel: a minute
        print(f"cold compile of all kernels (empty cache, fresh process): {cold_compile_seconds():.1f} s")
    shape = u_particle(0.34)
    ExcludedVolume(shape).compute(10)  # load from cache
    pack_study(shape, seed=0, lx=40.0, ly=40.0, height=20.0, max_fail=5, max_sweeps=2)

    ev = ExcludedVolume(shape).compute(samples=samples, seed=1)
    rate_nb = ev.samples / ev.seconds
    rng = np.random.default_rng(1)
    seg = shape.segments - shape.bounding_centre
    t0 = time.perf_counter()
    n_np = 20_000 if args.quick else 400_000
    ref.excluded_volume(seg, 1.0, shape.contact_range, n_np, rng)
    rate_np = n_np / (time.perf_counter() - t0)
    print(f"excluded volume, l/w = 0.34: {rate_nb / 1e6:.2f} M samples/s/core (Numba), "
          f"{rate_np / 1e6:.3f} M samples/s (NumPy, vectorised): ratio {rate_nb / rate_np:.0f}x")

    # the general case: a 5-segment polyline of the same rod length
    poly = c_particle(0.34, 180.0, 5)
    assert poly.n_segments == 5
    pack_study(poly, seed=0, lx=40.0, ly=40.0, height=20.0, max_fail=5, max_sweeps=2)
    evp = ExcludedVolume(poly).compute(samples=samples, seed=1)
    rate_poly = evp.samples / evp.seconds
    segp = poly.segments - poly.bounding_centre
    t0 = time.perf_counter()
    ref.excluded_volume(segp, 1.0, poly.contact_range, n_np, rng)
    rate_poly_np = n_np / (time.perf_counter() - t0)
    print(f"excluded volume, 5-segment polyline (c, 180 deg, u's length at l/w = 0.34): "
          f"{rate_poly / 1e6:.2f} M samples/s/core (Numba) = {100 * rate_poly / rate_nb:.0f} % of the u's; "
          f"{rate_poly_np / 1e6:.3f} M samples/s (NumPy, vectorised): ratio {rate_poly / rate_poly_np:.0f}x")

    def packing_line(label, shape):
        p = Packing(shape, **box).compute(seed=1)
        s = p.summary()
        rate = s["trial_moves"] / s["seconds_settle"]
        print(f"{'small' if args.quick else 'paper-size'} packing ({p.lx:g} x {p.ly:g} x {p.height:g} D, periodic), {label}: N = {s['n_particles']}, "
              f"total {s['seconds']:.2f} s (insert {s['seconds_insert']:.2f} s, {s['insert_attempts']} attempts, "
              f"{s['insert_attempts'] / s['seconds_insert'] / 1e6:.2f} M attempts/s; settle {s['seconds_settle']:.2f} s, "
              f"{s['trial_moves']} trial moves, {rate / 1e6:.2f} M trial moves/s; "
              f"measure {s['seconds_measure']:.2f} s)")
        return rate

    rates = {lw: packing_line(f"l/w = {lw}", u_particle(lw)) for lw in (0.34, 0.0, 1.0)}
    rate_poly_pack = packing_line("5-segment polyline (c, 180 deg, l/w = 0.34)", poly)
    print(f"5-segment polyline: {100 * rate_poly_pack / rates[0.34]:.0f} % of the u's trial moves/s at l/w = 0.34")

    if args.sweep:
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "dem.cli", "mc", "sweep", "--lw", "0:1.3:0.036", "--replicas", "3",
                            "--out", out, "--no-progress", "--jobs", "2"], check=True, capture_output=True)
            print(f"full sweep, 37 l/w x 3 replicas + 37 excluded volumes (2e6 samples) on 2 workers: "
                  f"{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
