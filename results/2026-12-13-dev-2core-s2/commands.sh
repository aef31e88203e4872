#!/bin/sh
# The measurements of this folder, in the order they were run (2-vCPU dev VM, see README.md).
# BEFORE is the binary of commit 49902f6 (divisions on the integration path), AFTER of the
# reciprocal change (db61dd7 and later); both built with `cargo build --release`.
set -e
OUT=${OUT:-results/2026-12-13-dev-2core-s2}
BEFORE=${BEFORE:-/tmp/sweep-before}
AFTER=${AFTER:-target/release/sweep}
# 1. Operation counts (deterministic).
$BEFORE bench --flops > $OUT/flops_before.md
$AFTER bench --flops > $OUT/flops_after.md
$AFTER bench --flops --json > $OUT/flops_after.json
# 2. Before/after, alternated twice, same instances (4096, ≈ 2800 steps each), GPU and CPU.
for k in 1 2; do
  $BEFORE bench --instances 4096 --steps 2000 --cpu-max 4096 --json > $OUT/ab_before_$k.json
  $AFTER  bench --instances 4096 --steps 2000 --cpu-max 4096 --json > $OUT/ab_after_$k.json
done
# 3. Scaling: 1e3 … 1e6 instances on the GPU path, CPU up to 1e5.
$AFTER bench --instances 1e3,1e4,1e5,1e6 --steps 200 --cpu-max 1e5 --json > $OUT/scaling.json
