"""DEM performance figures (printed, not asserted).

    python benchmarks/bench_dem.py

1. Our collapse deck's sphere-steps per second against a plain settled bed of
   free spheres (same material, contact model, neighbour settings and time
   step) with about the same number of spheres, in the same run.
2. The project's own overhead (rendering, parsing, fitting, pose fitting) as a
   share of a quick preparation and collapse.
3. .vtu parsing speed for a 10,000-sphere LIGGGHTS dump.
4. What a collapse's checkpoints cost: the same collapse (chunks of one period) with a checkpoint
   after every period and with none, in the same run, LIGGGHTS's process timed alone; its time
   outside its loops (set-ups, and the restarts written) per checkpoint, and that as a share of a
   simulated second of collapse (the default is one checkpoint per simulated second).
5. What a preparation's chunked, checkpointed shaking costs: the same preparation (the same pour) with
   its first shaking (40 periods) in chunks of one period and a checkpoint after every chunk, and in
   one run (chunks of 1,000 periods), LIGGGHTS's process timed alone; its time outside its loops per
   chunk (its set-up and its checkpoint), and that as a share of a simulated second at the defaults
   (6 chunks and one checkpoint per simulated second).

    python benchmarks/bench_dem.py 5      # only the items given
    python benchmarks/bench_dem.py --quick  # every item on shorter runs (a check that the script runs, not figures)
"""
from __future__ import annotations

import math
import re
import tempfile
import time
from pathlib import Path


#: the quick mode's column: a few dozen clumps, so that every item runs in seconds
QUICK_COLUMN = {"column_height": 0.006, "tube_diameter": 0.018, "plate_half_width": 0.04}


def loop_rate(log: Path) -> tuple[float, int, int]:
    """(sphere-steps/s, atoms, steps) of the last run in a LIGGGHTS log."""
    text = log.read_text()
    m = list(re.finditer(r"Loop time of ([\d.eE+-]+) on \d+ procs for (\d+) steps with (\d+) atoms", text))[-1]
    t, steps, atoms = float(m.group(1)), int(m.group(2)), int(m.group(3))
    return atoms * steps / t, atoms, steps


def liggghts_outside_loops(stage, run, written, exe) -> tuple[float, str]:
    """(wall s of the LIGGGHTS process minus the time in its run loops, its log) of a stage whose
    input is written (``written``, run by the binary ``exe``): everything LIGGGHTS does between runs
    (set-ups, restarts written)."""
    t = time.perf_counter()
    stage.execute(run, written, exe)
    wall = time.perf_counter() - t
    log = (run.path / "log.liggghts").read_text()
    return wall - sum(float(x) for x in re.findall(r"Loop time of ([\d.eE+-]+)", log)), log


def bench_prep_checkpoints(root: Path, quick: bool = False) -> None:
    """Benchmark 5 (``quick``: 8 periods of shaking instead of 40)."""
    import dataclasses

    from dem.liggghts.preparation import Preparation
    from dem.liggghts.specs import column_spec
    from dem.liggghts.runner import resolve_binary

    spec = column_spec(0.4, seed=5, preset="quick", t_prep=0.2 if quick else 1.0,  # 40 periods, with the ramp
                       **(QUICK_COLUMN if quick else {}))
    out = {}
    for periods, every in ((1000, 0.0), (1, 1 / 30)):
        stage = Preparation(dataclasses.replace(spec, chunk_periods=periods), root / f"chunks{periods}",
                            checkpoint_every=every)
        run = stage.run_dir()
        outside, log = liggghts_outside_loops(stage, run, stage.write_input(run), resolve_binary())
        runs = len(re.findall(r"Loop time of", log))
        out[periods] = (outside, runs, len(re.findall(r"^DEM_CHECKPOINT", log, flags=re.M)),
                        max((p.stat().st_size for p in run.path.glob("checkpoint.*.restart")), default=0),
                        sum(float(x) for x in re.findall(r"Loop time of ([\d.eE+-]+)", log)),
                        int(re.findall(r"^DEM_END (\d+)", log, flags=re.M)[-1]) * spec.dt)
    (o0, r0, _, _, loops0, sim), (o1, r1, n, size, _, _) = out[1000], out[1]
    per = (o1 - o0) / (r1 - r0)  # a chunk's set-up, its share of the checkpoints included
    shaking = loops0 / sim  # LIGGGHTS s per simulated s, over the pour and the shaking
    print(f"preparation checkpoints: {r1 - r0} more runs and {n} restarts ({size / 1e6:.2f} MB); LIGGGHTS outside "
          f"its loops {o1:.2f} s against {o0:.2f} s in one run: {per * 1e3:.1f} ms per chunk with its checkpoint; "
          f"at the defaults (6 chunks and 1 checkpoint per simulated s) at most {6 * per / shaking:.3%} of a "
          f"simulated s of shaking (~{shaking:.0f} s of LIGGGHTS each)")


def main(argv=None) -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("items", nargs="*", type=int, help="the items to run, 1-5 (default: all)")
    ap.add_argument("--quick", action="store_true", help="every item on shorter runs: checks the script, not figures")
    args = ap.parse_args(argv)
    items = set(args.items) or {1, 2, 3, 4, 5}
    if not items <= {1, 2, 3, 4, 5}:
        ap.error(f"items must be in 1-5, got {sorted(items - {1, 2, 3, 4, 5})}")
    root = Path(tempfile.mkdtemp(prefix="bench-dem-"))
    if items & {1, 2, 3, 4}:
        bench_collapse_items(root, items, args.quick)
    if 5 in items:
        bench_prep_checkpoints(root, args.quick)
    print(f"(runs kept in {root})")


def bench_collapse_items(root: Path, items: set, quick: bool = False) -> None:
    """Items 1-4 (items 1-3 share one quick preparation and collapse; ``quick``: shorter records)."""
    from dem import io
    from dem.liggghts.collapse import Collapse, collapse
    from dem.liggghts.deck import render
    from dem.liggghts.preparation import prepare
    from dem.liggghts.stage import deck_context, prime_seed
    from dem.liggghts.specs import column_spec
    from dem.liggghts.runner import execute
    from postprocess.vtk import read_frame

    spec = column_spec(0.4, seed=5, preset="quick", t_prep=0.1, t_collapse=0.1 if quick else 0.3,
                       **(QUICK_COLUMN if quick else {}))
    t0 = time.perf_counter()
    prep = prepare(spec, root)
    res = collapse(prep.run_dir, spec, 2.5)
    t2 = time.perf_counter()
    ours, atoms, steps = loop_rate(Path(res.run_dir) / "log.liggghts")

    # the reference bed, same sphere count, same settings
    ref_dir = root / "reference"
    ref_dir.mkdir()
    ctx = deck_context(spec, "reference")
    ctx["seeds"] = ctx["seeds"] + [prime_seed(7)]
    L = math.sqrt(atoms / 3.0) * spec.D * 1.2  # about three layers
    ctx.update({"restart": None, "box": {"xlo": 0.0, "xhi": L, "ylo": 0.0, "yhi": L, "zlo": -0.001, "zhi": 0.03},
                "n_spheres": atoms, "diameter": spec.D, "settle_steps": 30000, "steps": steps, "dump_out": None})
    io.write_text(ref_dir / "bed.in", render("reference_bed.lmp.j2", ctx))
    execute(ref_dir, "bed.in")
    ref, ref_atoms, _ = loop_rate(ref_dir / "log.liggghts")
    print(f"collapse deck: {ours / 1e6:.2f} M sphere-steps/s ({atoms} spheres in {atoms // prep.spheres_per_body} "
          f"clumps); settled bed of {ref_atoms} free spheres: {ref / 1e6:.2f} M; ratio {ours / ref:.0%} (goal >= 80%)")

    # overhead: everything but the LIGGGHTS processes
    lig = 0.0
    for d in (Path(prep.run_dir), Path(res.run_dir)):
        text = (d / "log.liggghts").read_text()
        lig += sum(float(x) for x in re.findall(r"Loop time of ([\d.eE+-]+)", text))
    wall = t2 - t0
    print(f"quick prepare + collapse: {wall:.1f} s wall, LIGGGHTS loops {lig:.1f} s; the rest (start-up, rendering, "
          f"parsing, fitting, poses) {wall - lig:.2f} s = {(wall - lig) / wall:.1%} (goal <= 5%)")

    # .vtu parsing of a 10k-sphere dump
    big = root / "big"
    big.mkdir()
    L = 0.08
    ctx.update({"n_spheres": 10000, "settle_steps": 10, "steps": 10, "dump_out": "bed.vtu",
                "box": {"xlo": 0.0, "xhi": L, "ylo": 0.0, "yhi": L, "zlo": -0.001, "zhi": 0.04}})
    io.write_text(big / "bed.in", render("reference_bed.lmp.j2", ctx))
    execute(big, "bed.in")
    t = time.perf_counter()
    n = 2 if quick else 20
    for _ in range(n):
        frame = read_frame(big / "bed.vtu")
    dt = (time.perf_counter() - t) / n
    print(f".vtu parsing: {len(frame.points)}-sphere dump in {dt * 1e3:.1f} ms = {1 / dt:.1f} dumps/s")

    # checkpoints: one after every period against none, the same prepared column, LIGGGHTS timed alone
    import dataclasses
    import shutil

    from dem.liggghts.runner import resolve_binary

    # a checkpoint can follow every period: a column prepared with chunks of one period (a collapse runs
    # its preparation's spec, chunk_periods included)
    per_period = dataclasses.replace(spec, chunk_periods=1)
    prep = prepare(per_period, root / "per-period")
    record = 0.2 if quick else 1.0
    timed = {}
    for every in (0.0, 1 / 30):  # the one run name: each in its own copy of the prepared column
        copy = root / f"every{every:.3f}" / Path(prep.run_dir).name
        shutil.copytree(prep.run_dir, copy, ignore=shutil.ignore_patterns("collapse-*", "run.lock"))
        stage = Collapse(copy, per_period, 2.0, t_collapse=record, checkpoint_every=every)
        run = stage.run_dir()
        written, exe = stage.write_input(run), resolve_binary()
        t = time.perf_counter()
        stage.execute(run, written, exe)
        wall = time.perf_counter() - t
        log = (run.path / "log.liggghts").read_text()
        loops = sum(float(x) for x in re.findall(r"Loop time of ([\d.eE+-]+)", log))
        steps = [int(x) for x in re.findall(r"^DEM_CHECKPOINT (\d+)", log, flags=re.M)]
        size = max((p.stat().st_size for p in run.path.glob("checkpoint.*.restart")), default=0)
        tm = io.read_json(run.path / "timing.json")
        stop = int(re.findall(r"^DEM_STOP (\d+)", log, flags=re.M)[-1])
        timed[every] = (wall, loops, len(steps), size, (stop - tm["t0_step"]) * tm["dt"])  # s simulated
    (w0, l0, _, _, sim), (w1, l1, n, size, _) = timed[0.0], timed[1 / 30]
    per = ((w1 - l1) - (w0 - l0)) / n
    print(f"checkpoints: {n} restarts of {size / 1e6:.2f} MB; LIGGGHTS outside its loops {w1 - l1:.2f} s against "
          f"{w0 - l0:.2f} s without: {per * 1e3:.1f} ms per checkpoint; at the default one per simulated s, "
          f"{per / (w0 / sim):.3%} of a simulated s of this collapse ({w0 / sim:.0f} s of LIGGGHTS each; "
          f"wall {w1:.1f} s against {w0:.1f} s)")


if __name__ == "__main__":
    main()
