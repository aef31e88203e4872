#!/bin/sh
# The measurements of this folder, in the order they were run (2-vCPU dev VM, see README.md).
# BEFORE is the binary of commit 8c87db7 (the end of the second session), AFTER this session's
# (commit in README.md); both built with `cargo build --release`.
set -e
OUT=${OUT:-results/2026-12-13-dev-2core-s3}
BEFORE=${BEFORE:-/tmp/wt-old/target/release/sweep}
AFTER=${AFTER:-target/release/sweep}
uptime > $OUT/load.txt
# 1. Before/after, alternated twice: the same 1e4 instances (≈ 2900 steps each), GPU and CPU.
for k in 1 2; do
  $BEFORE bench --instances 1e4 --steps 2000 --json > $OUT/ab_before_$k.json
  $AFTER  bench --instances 1e4 --steps 2000 --json > $OUT/ab_after_$k.json
done
# 2. The table: 1e3 … 1e6 instances on the GPU path, CPU f64 reference up to 1e5, same run.
$AFTER bench --instances 1e3,1e4,1e5,1e6 --steps 2000 --cpu-max 1e5 > $OUT/scaling.md
uptime >> $OUT/load.txt
# 3. Ablation: parameters read from the storage buffer at every use, same instances, same run.
$AFTER bench --instances 1e4 --steps 2000 --cpu-max 0 --ablation > $OUT/ablation.md
# 4. Thesis chapter 6 end to end on both backends.
rm -rf $OUT/thesis-ch6-gpu $OUT/thesis-ch6-cpu
/usr/bin/time -f "wall %e s, peak RSS %M kB" $AFTER run grids/thesis-ch6.toml --backend gpu --out $OUT/thesis-ch6-gpu > $OUT/thesis-ch6-gpu.log 2>&1
/usr/bin/time -f "wall %e s, peak RSS %M kB" $AFTER run grids/thesis-ch6.toml --backend cpu --out $OUT/thesis-ch6-cpu > $OUT/thesis-ch6-cpu.log 2>&1
uptime >> $OUT/load.txt
