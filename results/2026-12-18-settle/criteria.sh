#!/usr/bin/env bash
# Issue 16 item 2, the criteria: the 36 instances where adaptive settling differs most from the fixed
# 4 s settle on the 10⁴ grid (1000–1050 rpm, slip 17.5–27.5 rpm, 80–100 N m: stick–slip, settled
# at 1.3–1.7 s), on the CPU f64 reference at dt = 1e-4 s: fixed 4 / 6 / 8 s against adaptive
# settling with the default criteria and with one criterion tightened at a time. Prints cmp.py's
# largest differences against the fixed 4 s settle and the settling times.
#   results/2026-12-18-settle/criteria.sh        (SWEEP=…, WORK=… to change the binary or folder)
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
SWEEP=${SWEEP:-$HERE/../../target/release/sweep}
WORK=${WORK:-/tmp/settle-criteria}
mkdir -p "$WORK"
grid() { # name, the [sweep.steady] lines
  printf '[sweep]\nname = "%s"\nscenario = "steady"\nstep = 1e-4\n[sweep.steady]\n%b\n[axes]\n' "$1" "$2"
  printf '"operating.speed_rpm" = [1000, 1025, 1050]\n"controller.slip_rpm" = [17.5, 20, 25, 27.5]\n"operating.torque" = [80, 90, 100]\n'
}
variants=(
  "f4|settle_s = 4" "f6|settle_s = 6" "f8|settle_s = 8"
  "ad|settle = \"adaptive\""
  "u3e-5|settle = \"adaptive\"\nsettle_tol_u = 3e-5" "u2e-5|settle = \"adaptive\"\nsettle_tol_u = 2e-5"
  "rel3e-4|settle = \"adaptive\"\nsettle_tol_rel = 3e-4" "m16|settle = \"adaptive\"\nsettle_revs = 16"
)
for v in "${variants[@]}"; do
  name=${v%%|*}
  grid "$name" "${v#*|}" > "$WORK/$name.toml"
  [ -s "$WORK/r-$name/metrics.csv" ] || "$SWEEP" run "$WORK/$name.toml" --backend cpu --out "$WORK/r-$name" --no-plots --format csv -q >/dev/null || true
done
for v in "${variants[@]:1}"; do
  name=${v%%|*}
  echo "== fixed 4 s vs $name"
  python3 "$HERE/cmp.py" "$WORK/r-f4/metrics.csv" "$WORK/r-$name/metrics.csv" | grep -v '^ worst'
done
