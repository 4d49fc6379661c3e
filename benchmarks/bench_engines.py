"""Speed of the MuJoCo engine on a column of u-staples poured into the tube.

A loose random stack (dem.mujoco.pour, packing fraction 0.05) of N u-staples (l/w = 0.4, the
experiment's size) falls into the tube and piles up on the plate; the run is timed in windows,
with the noslip pass off and on.  Reported per window: steps per wall second and per core-second,
core-seconds per simulated second (process CPU time, one thread) and the mean number of contacts.

    python benchmarks/bench_engines.py            # N = 220, 0.5 s simulated, noslip 0 and 3
    python benchmarks/bench_engines.py --quick    # N = 40, a few seconds
    python benchmarks/bench_engines.py --no-liggghts   # MuJoCo alone

In the same run, LIGGGHTS on the quick column (the same l/w, ~220 clumps: a 0.1 s preparation,
then a collapse at Gamma = 2 whose run loops are timed): its core-seconds per simulated second,
and the ratio of the two engines.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dem.errors import DemError  # noqa: E402
from dem.mujoco.model import EngineSettings, PlateDrive, build_model, step  # noqa: E402
from dem.mujoco.pour import loose_stack  # noqa: E402
from dem.mujoco.truths import truth_spec  # noqa: E402


@dataclass(frozen=True)
class Window:
    """One timed stretch of the pour."""

    t_end: float  # simulated s at its end
    steps: int
    wall_s: float
    cpu_s: float
    contacts_mean: float

    @property
    def steps_per_s(self) -> float:
        """Steps per wall-clock second (depends on the machine's load)."""
        return self.steps / self.wall_s

    @property
    def steps_per_core_s(self) -> float:
        """Steps per second of this process's CPU time (robust to a loaded machine)."""
        return self.steps / self.cpu_s

    def core_s_per_sim_s(self, dt: float) -> float:
        return self.cpu_s / (self.steps * dt)


def pour(n: int, t_total: float, windows: int, noslip: int, iterations: int, seed: int = 1) -> tuple[list[Window], float]:
    import mujoco

    spec = truth_spec()
    settings = replace(EngineSettings(), noslip_iterations=noslip, iterations=iterations)
    poses = loose_stack(spec.shape, n, spec.tube_diameter / 2, seed)
    sm = build_model(spec, poses, settings, tube_height=float(poses.positions[:, 2].max()) + spec.w)
    data = mujoco.MjData(sm.model)
    drive = PlateDrive()
    per = max(1, int(round(t_total / windows / sm.dt)))
    out = []
    for _ in range(windows):
        contacts = 0
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(per):
            step(sm, data, drive)
            contacts += data.ncon
        out.append(Window(float(data.time), per, time.perf_counter() - w0, time.process_time() - c0, contacts / per))
    return out, sm.dt


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="40 staples, 0.03 s: a few seconds")
    parser.add_argument("--n", type=int, default=None, help="number of staples (default 220; quick 40)")
    parser.add_argument("--time", type=float, default=None, help="simulated seconds (default 0.5; quick 0.03)")
    parser.add_argument("--noslip", default="0,3", help="noslip_iterations to time, comma-separated (default 0,3)")
    parser.add_argument("--iterations", type=int, default=EngineSettings().iterations,
                        help=f"PGS iterations (default {EngineSettings().iterations})")
    parser.add_argument("--json", action="store_true", help="print the windows as JSON")
    parser.add_argument("--no-liggghts", action="store_true", help="time MuJoCo alone")
    args = parser.parse_args(argv)
    n = args.n if args.n is not None else (40 if args.quick else 220)
    t_total = args.time if args.time is not None else (0.03 if args.quick else 0.5)
    windows = 3 if args.quick else 8
    try:
        noslips = [int(x) for x in args.noslip.split(",")]
    except ValueError:
        parser.exit(2, f"error: --noslip takes integers separated by commas, got {args.noslip!r}\n")
    if not t_total > 0:
        parser.exit(2, f"error: --time must be > 0 s, got {t_total:g}\n")
    report = {}
    for noslip in noslips:
        try:
            rows, dt = pour(n, t_total, windows, noslip, args.iterations)
        except DemError as exc:
            parser.exit(2, f"error: {exc}\n")
        report[f"noslip{noslip}"] = [{**asdict(w), "steps_per_s": w.steps_per_s, "steps_per_core_s": w.steps_per_core_s,
                                      "core_s_per_sim_s": w.core_s_per_sim_s(dt)} for w in rows]
        if not args.json:
            print(f"N = {n}, noslip_iterations = {noslip}, PGS iterations = {args.iterations}, dt = {dt:.3g} s")
            print("  t_sim (s)  contacts  steps/s (wall)  steps/core-s  core-s per sim s")
            for w in rows:
                print(f"  {w.t_end:9.3f}  {w.contacts_mean:8.0f}  {w.steps_per_s:14.0f}  {w.steps_per_core_s:12.0f}  "
                      f"{w.core_s_per_sim_s(dt):16.1f}")
    if not args.no_liggghts:
        lig = liggghts_cost(args.quick)
        report["liggghts"] = lig
        mj = report[f"noslip{noslips[-1]}"][-1]["core_s_per_sim_s"]  # the piled column's last window
        if not args.json:
            print(f"LIGGGHTS, the quick column ({lig['bodies']} clumps, Gamma = 2): "
                  f"{lig['core_s_per_sim_s']:.1f} core-s per simulated s; MuJoCo (noslip {noslips[-1]}, last window) / "
                  f"LIGGGHTS = {mj / lig['core_s_per_sim_s']:.2f}")
    if args.json:
        print(json.dumps(report, indent=2))
    return 0


def liggghts_cost(quick: bool) -> dict:
    """LIGGGHTS's cost on the quick column: core-s of its run loops per simulated second of a collapse
    at Gamma = 2 (quick: a column of a few dozen clumps and 0.05 s)."""
    import re
    import tempfile

    from dem.liggghts.collapse import collapse
    from dem.liggghts.preparation import prepare
    from dem.liggghts.specs import column_spec

    small = {"column_height": 0.006, "tube_diameter": 0.018, "plate_half_width": 0.04} if quick else {}
    spec = column_spec(0.4, seed=1, preset="quick", t_prep=0.1, t_collapse=0.05 if quick else 0.5, **small)
    root = Path(tempfile.mkdtemp(prefix="bench-engines-"))
    prep = prepare(spec, root)
    res = collapse(prep.run_dir, spec, 2.0)
    loops = sum(float(x) for x in re.findall(r"Loop time of ([\d.eE+-]+)", (Path(res.run_dir) / "log.liggghts").read_text()))
    return {"bodies": prep.bodies, "sim_seconds": res.sim_seconds, "loop_seconds": loops,
            "core_s_per_sim_s": loops / res.sim_seconds, "run_dir": str(res.run_dir)}


if __name__ == "__main__":
    sys.exit(main())
