#!/bin/bash
# Run (or resume) fidelity-study campaigns in order, one after another, into the shared store
# runs/fidelity; finished runs are skipped.  Usage: bash studies/fidelity/run.sh NAME...
# (NAME = a spec in this directory without .toml; default: every spec).  Logs: logs/<name>.log
set -u
cd "$(dirname "$0")/../.."
mkdir -p logs
names=("$@")
[ ${#names[@]} -eq 0 ] && names=($(ls studies/fidelity/*.toml | xargs -n1 basename | sed 's/\.toml$//'))
for n in "${names[@]}"; do
    echo "$(date +%T) $n"
    dem campaign run "studies/fidelity/$n.toml" --no-progress > "logs/$n.log" 2>&1 || echo "$n: exit $?"
done
echo "$(date +%T) done"
