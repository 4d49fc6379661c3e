#!/bin/bash
# Run (or resume) fidelity-study campaigns one after another into the shared store runs/fidelity;
# finished runs are skipped.  Usage: bash studies/fidelity/run.sh NAME...  (NAME = a spec in this
# directory without .toml; default: every spec).  The names go into a queue file
# (logs/fidelity-queue.txt) that is read one line at a time, so it can be edited while the study runs.
# Logs: logs/<name>.log
set -u
cd "$(dirname "$0")/../.."
mkdir -p logs
queue=logs/fidelity-queue.txt
if [ $# -gt 0 ]; then printf '%s\n' "$@" > "$queue"
elif [ ! -s "$queue" ]; then ls studies/fidelity/*.toml | xargs -n1 basename | sed 's/\.toml$//' > "$queue"; fi
status=0
while [ -s "$queue" ]; do
    n=$(head -n1 "$queue"); sed -i 1d "$queue"
    echo "$(date +%T) $n"
    dem campaign run "studies/fidelity/$n.toml" --no-progress > "logs/$n.log" 2>&1 || { echo "$n: exit $?"; status=1; }
done
echo "$(date +%T) done"
exit $status  # 1 when any campaign did not finish all its runs (see its log)
