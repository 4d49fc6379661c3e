#!/bin/bash
# Run (or resume) fidelity-study II campaigns one after another into the shared store ($DEM_STORE, default
# runs/fidelity2); finished runs are skipped.  Usage: bash studies/fidelity2/run.sh NAME...  (NAME = a spec
# in this directory without .toml).  Run it from an installed copy (a separate worktree and venv), so that
# editing the code does not break running workers.  Logs: logs/<name>.log
# Exit status: 0 when every campaign finished all its runs, 1 when any did not (see its log), 2 on bad use.
set -u
cd "$(dirname "$0")/../.."
if [ $# -eq 0 ]; then echo "usage: bash studies/fidelity2/run.sh NAME... (specs in studies/fidelity2 without .toml)" >&2; exit 2; fi
for n in "$@"; do
    if [ ! -f "studies/fidelity2/$n.toml" ]; then echo "run.sh: no spec studies/fidelity2/$n.toml" >&2; exit 2; fi
done
store=${DEM_STORE:-runs/fidelity2}
if [ -e "$store" ] && [ ! -d "$store" ]; then echo "run.sh: DEM_STORE=$store is not a directory" >&2; exit 2; fi
mkdir -p logs
status=0
for n in "$@"; do
    echo "$(date +%T) $n"
    dem campaign run "studies/fidelity2/$n.toml" --root "$store" --no-progress > "logs/$n.log" 2>&1 || { echo "$n: exit $?"; status=1; }
done
echo "$(date +%T) done"
exit $status
