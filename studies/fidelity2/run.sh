#!/bin/bash
# Run (or resume) fidelity-study II campaigns one after another into the shared store ($DEM_STORE, default
# runs/fidelity2): studies/run.sh with this study's specs by name.  Usage: bash studies/fidelity2/run.sh NAME...
# (NAME = a spec in this directory without .toml).  Exit status as studies/run.sh's.
set -u
here="$(cd "$(dirname "$0")" && pwd)"
if [ $# -eq 0 ]; then echo "usage: bash studies/fidelity2/run.sh NAME... (specs in studies/fidelity2 without .toml)" >&2; exit 2; fi
specs=()
for n in "$@"; do
    if [ ! -f "$here/$n.toml" ]; then echo "run.sh: no spec studies/fidelity2/$n.toml" >&2; exit 2; fi
    specs+=("studies/fidelity2/$n.toml")
done
DEM_STORE=${DEM_STORE:-runs/fidelity2} exec bash "$here/../run.sh" "${specs[@]}"
