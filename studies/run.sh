#!/bin/bash
# Run (or resume) campaigns one after another into one store ($DEM_STORE, default runs/study); finished runs
# are skipped, interrupted ones resume from their checkpoints.  Usage: bash studies/run.sh SPEC.toml...
# Run it from an installed copy (a separate worktree and venv), so that editing the code does not break
# running workers.  Logs: logs/<spec name>.log.  Workers: $DEM_WORKERS (default: one per core).
# Exit status: 0 when every campaign finished all its runs, 1 when any did not (see its log), 2 on bad use.
set -u
cd "$(dirname "$0")/.."
if [ $# -eq 0 ]; then echo "usage: bash studies/run.sh SPEC.toml... (paths from the repository root)" >&2; exit 2; fi
for s in "$@"; do
    if [ ! -f "$s" ]; then echo "run.sh: no spec $s" >&2; exit 2; fi
done
store=${DEM_STORE:-runs/study}
if [ -e "$store" ] && [ ! -d "$store" ]; then echo "run.sh: DEM_STORE=$store is not a directory" >&2; exit 2; fi
workers=()
if [ -n "${DEM_WORKERS:-}" ]; then workers=(--workers "$DEM_WORKERS"); fi
mkdir -p logs
status=0
for s in "$@"; do
    n=$(basename "$s" .toml)
    echo "$(date +%T) $n"
    dem campaign run "$s" --root "$store" --no-progress "${workers[@]}" > "logs/$n.log" 2>&1 || { echo "$n: exit $?"; status=1; }
done
echo "$(date +%T) done"
exit $status
