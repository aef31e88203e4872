#!/bin/sh
# Runs the grids of this folder on lavapipe into $OUT (default /tmp/orbit/runs) and prints
# each run's wall time; stats.py then reads the metrics. SWEEP: the binary (default target/release/sweep).
# `sweep run` exits 2 when some instances are infeasible (the 10⁴ grid has 1000): keep going.
cd "$(dirname "$0")"
SWEEP=${SWEEP:-../../target/release/sweep}
OUT=${OUT:-/tmp/orbit/runs}
mkdir -p "$OUT"
for g in ${GRIDS:-ch6-fixed-equilibrium ch6-adaptive-equilibrium ch6-adaptive-periodic ch6-fixed-periodic ch6-fixed10-equilibrium ch6-fixed2-equilibrium ch6-fixed2-periodic ch6-fixed1-equilibrium ch6-fixed1-periodic g4-fixed-equilibrium g4-adaptive-equilibrium g4-adaptive-periodic g4-fixed-periodic g4-fixed10-equilibrium g4-fixed2-periodic}; do
  rm -rf "$OUT/$g"
  /usr/bin/time -f "$g wall %e s" "$SWEEP" run $g.toml --backend gpu --out "$OUT/$g" --no-plots --format csv -q >/dev/null
done
