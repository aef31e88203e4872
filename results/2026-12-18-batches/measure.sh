#!/bin/bash
# The measurement of README.md: `sweep run` with the old default batch (--batch 256) and the new
# one (from the adapter), and `sweep bench` at the same instance count and steps, alternated,
# twice, on lavapipe; `uptime` before each. Run from the repository root after `cargo build --release`.
set -u
BIN=${BIN:-target/release/sweep}
G=results/2026-12-18-batches/grid-1e5.toml
OUT=${OUT:-/tmp/sweep-batches}
STEPS=${STEPS:-4300}
rm -rf "$OUT"; mkdir -p "$OUT"
rate() { python3 -c "
import json,sys
m=json.load(open('$1/manifest.json')); s=m['sessions'][-1]; w=s['instance_steps']; n=w['settling']+w['measuring']
print(f\"instance-steps {n:.4e}, integrate {s['timings_s']['integrate']:.1f} s ({n/s['timings_s']['integrate']:.3e}/s), prepare {s['timings_s']['prepare']:.1f} s, wall $2 s ({n/float('$2'):.3e}/s)\")"; }
for rep in 1 2; do
  for batch in 256 adapter; do
    echo "== rep $rep: sweep run, batch $batch; $(uptime)"
    d="$OUT/run-$batch-$rep"
    flag=(); [ "$batch" = 256 ] && flag=(--batch 256)
    t0=$(date +%s.%N)
    "$BIN" run "$G" --out "$d" --no-plots "${flag[@]}" 2>&1 | grep -E "batch|results:"
    t1=$(date +%s.%N)
    rate "$d" "$(python3 -c "print(f'{$t1-$t0:.1f}')")"
  done
  echo "== rep $rep: sweep bench; $(uptime)"
  "$BIN" bench --backend gpu --instances 1e5 --steps "$STEPS" --cpu-max 0 -q
done
echo "== end; $(uptime)"
