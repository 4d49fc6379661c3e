"""Restitution of a dropped staple in both engines: which MuJoCo restitution matches LIGGGHTS's?

Usage: python studies/engines/restitution.py [--lw 1.0] [--random 8] [--seed 1] [--phases 9] --out DIR

One staple of the A/B's column (the quick preset's material and time step, l/w = 1.0) is released
at rest onto the plate so that it hits it at 0.3 and 1.0 m/s, flat (the u's plane parallel to the
plate) and in ``--random`` seeded random orientations, in LIGGGHTS (dem.liggghts.drop: the column
decks' clump, fix multisphere, plate mesh and contact model) at spec restitution 0.5, 0.3, 0.2, and in
MuJoCo (dem.mujoco.truths.staple_drop; each orientation from ``--phases`` heights spread over one
step's fall, averaged) at 0.2, 0.25, 0.3, 0.34.  A drop's e = -v_after / v_before, the centre of
mass's vertical velocity just after the first contact over just before (0 if the staple never
left the plate within 0.1 s of the impact); ke_ratio: the kinetic energy (translational +
rotational) after over before.  LIGGGHTS's single sphere (the clump's) at each spec is the check
of the contact law (orientation "sphere"), at the column's time step and at a quarter of it
(dt_fraction 0.05).  A near-flat drop (``tilt5``: 5 degrees about the u's in-plane diagonal) is
reported beside the others, not in the means.

Writes DIR/restitution.csv (engine, spec_e, orientation, impact_speed, e, ke_ratio, left_plate, lw,
dt_fraction: LIGGGHTS's Rayleigh times per step, empty for MuJoCo) and prints the summary per
engine, spec and speed, and the MuJoCo restitution whose mean e (and mean KE ratio) over the
orientations at 0.3 m/s matches LIGGGHTS's at its default 0.5.
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace

import numpy as np
import pandas as pd

from dem import io
from dem.errors import DemError
from dem.liggghts.drop import AFTER_IMPACT, drop, orientations
from dem.liggghts.specs import G, column_spec
from dem.mujoco.model import EngineSettings
from dem.mujoco.truths import drop_heights, staple_drop

LIGGGHTS_SPECS = (0.5, 0.3, 0.2)
MUJOCO_SPECS = (0.2, 0.25, 0.3, 0.34)
SPEEDS = (0.3, 1.0)
#: the sphere's check also at a quarter of the column's time step (Rayleigh times per step)
FINE_DT_FRACTION = 0.05
#: the near-flat drop, reported beside the brief's set and left out of the means
NEAR_FLAT = "tilt5"


def near_flat() -> tuple:
    """The unit quaternion (w, x, y, z) of a 5 degree turn about the body's in-plane diagonal (1, 1, 0)."""
    h = math.radians(5.0) / 2
    return (math.cos(h), math.sin(h) / math.sqrt(2), math.sin(h) / math.sqrt(2), 0.0)


def liggghts_rows(lw: float, poses: dict, log=print) -> list[dict]:
    rows = []
    for e in LIGGGHTS_SPECS:
        spec = column_spec(lw, restitution=e)
        for v in SPEEDS:
            for dt_fraction in (spec.dt_fraction, FINE_DT_FRACTION):
                r = drop(replace(spec, dt_fraction=dt_fraction), impact_speed=v, sphere=True)
                rows.append(_row("liggghts", e, "sphere", v, r.e, r.ke_ratio, r.left_plate, lw, dt_fraction))
            for name, quat in poses.items():
                r = drop(spec, quat, v)
                rows.append(_row("liggghts", e, name, v, r.e, r.ke_ratio, r.left_plate, lw, spec.dt_fraction))
            log(f"liggghts e={e:g} v={v:g}: done")
    return rows


def mujoco_rows(lw: float, poses: dict, phases: int, log=print) -> list[dict]:
    rows, settings = [], EngineSettings()
    for e in MUJOCO_SPECS:
        spec = column_spec(lw, restitution=e)
        for v in SPEEDS:
            heights = drop_heights(v * v / (2 * G), phases, settings.dt(spec.f))
            for name, quat in poses.items():
                drops = [staple_drop(spec, settings, h, quat, seconds=v / G + AFTER_IMPACT) for h in heights]
                rows.append(_row("mujoco", e, name, v, float(np.mean([d.e for d in drops])),
                                 float(np.mean([d.ke_ratio for d in drops])),
                                 all(d.left_plate for d in drops), lw, math.nan))
            log(f"mujoco e={e:g} v={v:g}: done")
    return rows


def _row(engine, spec_e, orientation, speed, e, ke_ratio, left_plate, lw, dt_fraction) -> dict:
    return {"engine": engine, "spec_e": spec_e, "orientation": orientation, "impact_speed": speed, "e": e,
            "ke_ratio": ke_ratio, "left_plate": bool(left_plate), "lw": lw, "dt_fraction": dt_fraction}


def summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per engine, spec and impact speed, over the staple's orientations (flat and the random ones):
    e's mean, min and max, the mean KE ratio, the drops that left the plate, the flat and
    near-flat drops' e; and the sphere's e at the column's time step."""
    keys = ["engine", "spec_e", "impact_speed"]
    staples = table[(table.orientation == "flat") | table.orientation.str.startswith("random")]
    out = (staples.groupby(keys)
           .agg(e_mean=("e", "mean"), e_min=("e", "min"), e_max=("e", "max"), ke_ratio_mean=("ke_ratio", "mean"),
                left_plate=("left_plate", "sum"), drops=("e", "size")).reset_index())

    def column(rows):
        values = rows.set_index(keys).e
        return [values.get(k, np.nan) for k in zip(out.engine, out.spec_e, out.impact_speed)]

    out["e_flat"] = column(table[table.orientation == "flat"])
    out["e_" + NEAR_FLAT] = column(table[table.orientation == NEAR_FLAT])
    out["e_sphere"] = column(table[(table.orientation == "sphere") & (table.dt_fraction != FINE_DT_FRACTION)])
    return out


def matching_restitution(summ: pd.DataFrame, target_spec: float = 0.5, speed: float = 0.3,
                         by: str = "e_mean") -> dict:
    """The MuJoCo spec restitution whose ``by`` (a column of :func:`summary`) at ``speed`` is nearest
    LIGGGHTS's at ``target_spec``, and the spec that linear interpolation between MuJoCo's bracketing
    specs gives (nan outside them)."""
    at = summ[summ.impact_speed == speed]
    target = float(at[(at.engine == "liggghts") & (at.spec_e == target_spec)][by].iloc[0])
    mj = at[at.engine == "mujoco"].sort_values("spec_e")
    x, y = mj.spec_e.to_numpy(), mj[by].to_numpy()
    k = int(np.argmin(np.abs(y - target)))
    interpolated = math.nan
    for i in range(len(x) - 1):
        if min(y[i], y[i + 1]) <= target <= max(y[i], y[i + 1]) and y[i] != y[i + 1]:
            interpolated = float(x[i] + (target - y[i]) * (x[i + 1] - x[i]) / (y[i + 1] - y[i]))
            break
    return {"by": by, "liggghts_spec": target_spec, "liggghts": target, "mujoco_nearest_spec": float(x[k]),
            "mujoco_nearest": float(y[k]), "mujoco_interpolated_spec": interpolated}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="restitution.py", description=__doc__.splitlines()[0])
    parser.add_argument("--lw", type=float, default=1.0, help="the staple's l/w (default 1.0, the A/B's)")
    parser.add_argument("--random", type=int, default=8, help="random orientations besides the flat one (default 8)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the random orientations (default 1)")
    parser.add_argument("--phases", type=int, default=9, help="MuJoCo: drops per orientation over one step's fall")
    parser.add_argument("--out", required=True, help="folder for restitution.csv")
    args = parser.parse_args(argv)
    try:
        if not 1 <= args.phases <= 100:
            raise DemError(f"--phases must be an integer in [1, 100], got {args.phases}")
        column_spec(args.lw)  # a bad l/w: one line, before anything runs
        poses = {**orientations(args.random, args.seed), NEAR_FLAT: near_flat()}
        out = io.ensure_writable_dir(args.out)
        log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
        table = pd.DataFrame(liggghts_rows(args.lw, poses, log) + mujoco_rows(args.lw, poses, args.phases, log))
    except DemError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    io.write_csv(out / "restitution.csv", table)
    summ = summary(table)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(summ.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
    for by in ("e_mean", "ke_ratio_mean"):
        m = matching_restitution(summ, by=by)
        print(f"{by} at 0.3 m/s: LIGGGHTS at spec e = {m['liggghts_spec']:g}: {m['liggghts']:.3f}; nearest MuJoCo "
              f"spec {m['mujoco_nearest_spec']:g} ({m['mujoco_nearest']:.3f}); interpolated MuJoCo spec "
              f"{m['mujoco_interpolated_spec']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
