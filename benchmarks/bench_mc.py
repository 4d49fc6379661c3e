"""Monte Carlo performance figures (printed, not asserted).

    python benchmarks/bench_mc.py            # kernels, one packing, NumPy ratio
    python benchmarks/bench_mc.py --sweep    # also the full 37-point x 3-replica sweep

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
        "print(time.perf_counter()-t)"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", action="store_true", help="also time the full sweep (minutes)")
    ap.add_argument("--samples", type=int, default=10_000_000)
    args = ap.parse_args()

    from dem.excluded_volume import ExcludedVolume
    from dem.geometry import u_particle
    from dem.mc import reference as ref
    from dem.packing import Packing
    from dem.study import pack_study

    print(f"cold compile of all kernels (empty cache, fresh process): {cold_compile_seconds():.1f} s")
    shape = u_particle(0.34)
    ExcludedVolume(shape).compute(10)  # load from cache
    pack_study(shape, seed=0, lx=40.0, ly=40.0, height=20.0, max_fail=5, max_sweeps=2)

    ev = ExcludedVolume(shape).compute(samples=args.samples, seed=1)
    rate_nb = ev.samples / ev.seconds
    rng = np.random.default_rng(1)
    seg = shape.segments - shape.bounding_centre
    t0 = time.perf_counter()
    n_np = 400_000
    ref.excluded_volume(seg, 1.0, shape.contact_range, n_np, rng)
    rate_np = n_np / (time.perf_counter() - t0)
    print(f"excluded volume, l/w = 0.34: {rate_nb / 1e6:.2f} M samples/s/core (Numba), "
          f"{rate_np / 1e6:.3f} M samples/s (NumPy, vectorised): ratio {rate_nb / rate_np:.0f}x")

    for lw in (0.34, 0.0, 1.0):
        p = Packing(u_particle(lw)).compute(seed=1)
        s = p.summary()
        print(f"paper-size packing (52 D cube, periodic), l/w = {lw}: N = {s['n_particles']}, "
              f"total {s['seconds']:.2f} s (insert {s['seconds_insert']:.2f} s, {s['insert_attempts']} attempts, "
              f"{s['insert_attempts'] / s['seconds_insert'] / 1e6:.2f} M attempts/s; settle {s['seconds_settle']:.2f} s, "
              f"{s['trial_moves']} trial moves, {s['trial_moves'] / s['seconds_settle'] / 1e6:.2f} M trial moves/s; "
              f"measure {s['seconds_measure']:.2f} s)")

    if args.sweep:
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "dem.cli", "mc", "sweep", "--lw", "0:1.3:0.036", "--replicas", "3",
                            "--out", out, "--no-progress", "--jobs", "2"], check=True, capture_output=True)
            print(f"full sweep, 37 l/w x 3 replicas + 37 excluded volumes (2e6 samples) on 2 workers: "
                  f"{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
