#!/usr/bin/env bash
# The job-array recipe of docs/running.md, run as written on a single-node Slurm
# (tests/slurm/start-cluster.sh): an array of 3 shards with --requeue, one task requeued mid-run,
# a duplicate submission of one task racing the original on the same folder, then the documented
# merge. The merged metrics.csv must equal an unsharded run's byte for byte.
#
# Usage: job-array.sh SWEEP_BINARY WORK_DIR   (run from the repository root)
set -euo pipefail
bin=$(readlink -f "$1")
work=$2
root=$(pwd)
rm -rf "$work"
mkdir -p "$work"
export PATH="$(dirname "$bin"):$PATH"

# The recipe, taken from the docs: the first sh block after the heading is the array script, the
# second the merge.
python3 - "$root/docs/running.md" "$work" <<'PY'
import re, sys
text = open(sys.argv[1]).read()
section = text.split("## Sharding on Slurm job arrays", 1)[1].split("\n## ", 1)[0]
blocks = re.findall(r"```sh\n(.*?)```", section, re.S)
assert len(blocks) >= 2, f"expected the array script and the merge in the docs, found {len(blocks)} blocks"
open(f"{sys.argv[2]}/shard.sh", "w").write(blocks[0])
open(f"{sys.argv[2]}/merge.sh", "w").write("#!/bin/bash\nset -euo pipefail\n" + blocks[1])
PY

grid=tests/slurm/grid.toml
export GRID=$grid OUT=$work/runs N=3

echo "reference: the unsharded run"
sweep run "$grid" --backend cpu --out "$work/full" --no-plots > "$work/full.log" 2>&1

submit() {
  sbatch --parsable --chdir="$root" --cpus-per-task=1 --output="$work/slurm-%A_%a.out" "$@" "$work/shard.sh"
}
array=$(submit --array=1-3)
dup=$(submit --array=2)
echo "array job $array, duplicate of task 2: job $dup"

state() { squeue -h -j "$1" -o %T 2>/dev/null | head -1; }
# Requeue task 1 once its journal holds a batch (mid-run).
journal="$OUT/shard-1-of-3/journal.jsonl"
for _ in $(seq 1 600); do
  if [ "$(state "${array}_1")" = RUNNING ] && [ -s "$journal" ]; then
    break
  fi
  sleep 0.1
done
if [ "$(state "${array}_1")" = RUNNING ]; then
  scontrol requeue "${array}_1"
  echo "requeued task 1 with $(wc -l < "$journal") journal lines"
  # A requeued job waits two minutes before it is eligible again; let it go sooner. Not at once:
  # slurmd revokes the job's credential at the requeue with one-second granularity, and a launch
  # within that second is killed as "non-startable" (seen on this machine).
  for _ in $(seq 1 50); do
    [ "$(state "${array}_1")" = PENDING ] && break
    sleep 0.1
  done
  sleep 3
  scontrol update jobid="${array}_1" StartTime=now
  requeued=1
else
  echo "task 1 finished before it could be requeued" >&2
  requeued=0
fi

# Wait for every job to leave the queue (bounded).
for _ in $(seq 1 900); do
  if [ -z "$(squeue -h -j "$array,$dup" 2>/dev/null)" ]; then
    break
  fi
  sleep 0.2
done
if [ -n "$(squeue -h -j "$array,$dup" 2>/dev/null)" ]; then
  echo "jobs still queued after 180 s:" >&2
  squeue >&2
  exit 1
fi
for f in "$work"/slurm-*.out; do
  echo "== $(basename "$f")"
  tail -3 "$f"
done

(cd "$root" && bash "$work/merge.sh")
if cmp "$work/full/metrics.csv" "$OUT/metrics.csv"; then
  echo "merged metrics.csv equals the unsharded run ($(wc -l < "$OUT/metrics.csv") lines); requeued: $requeued"
else
  echo "merged metrics.csv differs from the unsharded run" >&2
  diff <(sort "$work/full/metrics.csv") <(sort "$OUT/metrics.csv") | head >&2 || true
  exit 1
fi
[ "$requeued" = 1 ]
