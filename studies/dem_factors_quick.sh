#!/usr/bin/env bash
# First look at what the quick DEM column responds to (docs/dem-validity.md).
# Each line prepares (or reuses) a column and collapses it at two or three Gamma;
# results land in runs/factors/.../collapse-*/result.json.  Resumable: rerun to continue.
set -euo pipefail
cd "$(dirname "$0")/.."
DEM=${DEM:-.venv/bin/dem}
ROOT=${ROOT:-runs/factors}
c() { "$DEM" column collapse --lw 0.4 --seed 1 --preset quick --root "$ROOT" --jobs 2 "$@"; }
c --gamma 1.5,2,3                                # baseline: E 1e7 Pa, friction 0.5, spacing D
c --gamma 2,3 --set friction=0.3 --set wall_friction=0.3
c --gamma 2,3 --set friction=0.8 --set wall_friction=0.8
c --gamma 2,3 --set spacing=0.5                  # smoother clumps, twice the spheres
c --gamma 2,3 --set youngs=1e8                   # stiffer: about 3.2x the steps
