"""MPI on the experiment's column: `mpirun -np 2` (domain split in x and y, `processors * * 1`)
against 1 process, the same collapse deck, in the same run (printed, not asserted).

    python benchmarks/bench_mpi.py [--root DIR] [--seconds 0.3] [--repeats 2] [--prepare-only]
    python benchmarks/bench_mpi.py --quick   # the quick column, 0.02 s, once (checks the script, not figures)

The column is the experiment's (tube 4.4 cm, prepared height 3 cm at phi_prep 0.195: about 1,070
clumps at l/w = 0.4) with the quick preset's material and time step and a short preparation
(`t_prep` 0.2 s: the speed of a step depends on the number of spheres and contacts, not on how
long the column was shaken).  It is prepared once into ROOT (reused on a rerun); each
collapse then runs `--seconds` of Gamma = 2 (after the ramp) from the same restart, once with 1
process and once with 2, alternating, `--repeats` times.  Needs a quiet machine: both cores (the
preparation is not measured: `--prepare-only` makes it beforehand, on a busy machine if need be).
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import time
from pathlib import Path


def loop_seconds(log: Path) -> float:
    """Sum of LIGGGHTS's 'Loop time' over the runs of a log (s)."""
    return sum(float(m) for m in re.findall(r"Loop time of ([\d.eE+-]+) on", log.read_text()))


def main(argv=None) -> None:
    from dem.liggghts.collapse import collapse
    from dem.liggghts.preparation import prepare
    from dem.liggghts.specs import column_spec

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default="/tmp/bench-mpi")
    ap.add_argument("--seconds", type=float, default=0.3, help="simulated seconds per collapse run")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--prepare-only", action="store_true", help="make (or reuse) the column, measure nothing")
    ap.add_argument("--quick", action="store_true", help="the quick column, 0.02 s, once: checks the script")
    args = ap.parse_args(argv)
    if args.seconds <= 0 or args.repeats < 1:
        ap.error(f"--seconds must be > 0 and --repeats >= 1, got {args.seconds} and {args.repeats}")
    if args.quick:
        args.seconds, args.repeats = 0.01, 1
        spec = column_spec(0.4, seed=1, preset="quick", t_prep=0.05, column_height=0.006, tube_diameter=0.018,
                           plate_half_width=0.04)  # a few dozen clumps
    else:
        spec = column_spec(0.4, seed=1, preset="quick", dt_fraction=0.2, tube_diameter=0.044, column_height=0.03,
                           plate_half_width=0.15, t_prep=0.2, phi_prep=0.195)
    t0 = time.perf_counter()
    prep = prepare(spec, args.root)
    print(f"column: {prep.bodies} bodies, {prep.bodies * prep.spheres_per_body} spheres, "
          f"prepared in {time.perf_counter() - t0:.0f} s here ({prep.wall_seconds:.0f} s when made)")
    if args.prepare_only:
        return
    walls = {1: [], 2: []}
    heights = {1: [], 2: []}
    for rep in range(args.repeats):
        for procs in (1, 2):
            # a fresh collapse directory each time: the record of the run is not reused
            t_c = args.seconds + 1e-6 * (rep * 2 + procs)  # a distinct run name per measurement
            res = collapse(prep.run_dir, spec, 2.0, t_collapse=t_c, dump_periods=1000, mpi_procs=procs)
            d = Path(res.run_dir)
            walls[procs].append(loop_seconds(d / "log.liggghts"))
            heights[procs].append(res.h0)
            shutil.rmtree(d / "frames", ignore_errors=True)
    one, two = min(walls[1]), min(walls[2])
    sim = args.seconds + spec.ramp_periods / spec.f
    print(json.dumps({
        "bodies": prep.bodies, "sim_seconds": sim,
        "wall_1proc_s": walls[1], "wall_2proc_s": walls[2],
        "core_s_per_sim_s_1proc": one / sim, "wall_s_per_sim_s_2proc": two / sim,
        "speedup_2_over_1": one / two, "h0_1proc": heights[1][0], "h0_2proc": heights[2][0],
    }, indent=1))
    print(f"mpirun -np 2 is {one / two:.2f}x faster than 1 process on this column "
          f"({'use it' if one / two >= 1.3 else 'below the 1.3x threshold: run fills side by side instead'})")


if __name__ == "__main__":
    main()
