#!/usr/bin/env bash
# Issue 16: which start and settle to make the default, at today's default step (the automatic rule).
# For grids/thesis-ch6.toml (ch6) and the 10⁴ grid of results/2026-12-18-settle (g4, no `step`
# line: the rule's step), writes every candidate with its start and settle explicit (so the runs do
# not depend on the binary's defaults) and runs it:
#   {equilibrium, periodic} × {fixed 4, 3, 2 s; adaptive (bound 4 s)}; from the orbit also fixed
#   1.5 s and adaptive bounded at 2 s (adaptive2),
#   the reference: fixed 10 s from the equilibrium (ref10),
#   its checks: fixed 15 s from the equilibrium (ref15; g4-ref15-low: 1000–1200 rpm only), fixed 10 s
#   from the orbit (ref10-periodic:
#   a perturbed start), and fixed 10 s at dt = 1e-4 s (ref10-dt1e-4; g4: every 4th speed only).
# stats.py then prints the tables.
#   results/2026-12-24-default-start/run.sh    # ch6 on the CPU f64 reference (BACKEND_CH6=cpu), the 10⁴
#                                               # grid on lavapipe (BACKEND_G4=gpu), WORK=/tmp/default-start
#   ONLY="g4-ref10 g4-fixed2-periodic" run.sh         # some runs only
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
REPO=$(cd "$HERE/../.." && pwd)
SWEEP=${SWEEP:-$REPO/target/release/sweep}
WORK=${WORK:-/tmp/default-start}
# ch6 on the CPU: 255 instances integrate in seconds there, while lavapipe's shader build alone
# takes about a minute of CPU on this 2-core VM. The 10⁴ grid on lavapipe (≈ 15× the CPU's steps per
# core-second). Each grid's runs are compared only with the same grid's reference, on one backend.
BACKEND_CH6=${BACKEND_CH6:-cpu}
BACKEND_G4=${BACKEND_G4:-gpu}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/xdg-$(id -u)-default-start}
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
mkdir -p "$WORK/grids" "$WORK/runs"
ln -sfn "$REPO/vehicles" "$WORK/vehicles"
ln -sfn "$REPO/maps" "$WORK/maps"

# grid SOURCE NAME START SETTLE [STEP] [SPEEDS]: SOURCE without its step line and name, with
# [sweep.steady] start/settle (SETTLE: a number of seconds, fixed, or "adaptive"), STEP if given,
# and the speed axis replaced by SPEEDS if given.
grid() {
  local src=$1 name=$2 start=$3 settle=$4 step=${5:-} speeds=${6:-} steady
  if [ "${settle#adaptive}" != "$settle" ]; then # adaptive, bound 4 s; adaptiveN: bound N s
    steady="start = \"$start\"\nsettle = \"adaptive\"\nsettle_s = ${settle#adaptive}"
    [ "$settle" = adaptive ] && steady="${steady}4"
  else
    steady="start = \"$start\"\nsettle = \"fixed\"\nsettle_s = $settle"
  fi
  sed -e '/^step = /d' -e "s/^name = .*/name = \"$name\"/" "$src" |
    sed -e "s/^\[sweep\]$/[sweep]${step:+\nstep = $step}/" |
    sed -e "s/^\[base\]$/[sweep.steady]\n$steady\n\n[base]/" |
    { if [ -n "$speeds" ]; then sed -e "s/^\"operating.speed_rpm\" = .*/\"operating.speed_rpm\" = $speeds/"; else cat; fi; } \
    > "$WORK/grids/$name.toml"
}
G4=$REPO/results/2026-12-18-time-to-answer/grid1e4.toml
CH6=$REPO/grids/thesis-ch6.toml
for p in ch6 g4; do
  [ $p = ch6 ] && src=$CH6 || src=$G4
  for start in equilibrium periodic; do
    for s in 4 3 2; do grid "$src" "$p-fixed$s-$start" $start $s; done
    grid "$src" "$p-adaptive-$start" $start adaptive
  done
  grid "$src" "$p-fixed1.5-periodic" periodic 1.5
  grid "$src" "$p-adaptive2-periodic" periodic adaptive2
  grid "$src" "$p-ref10" equilibrium 10
  grid "$src" "$p-ref15" equilibrium 15
  grid "$src" "$p-ref10-periodic" periodic 10
done
grid "$CH6" ch6-ref10-dt1e-4 equilibrium 10 1e-4
# The 15 s check on the low speeds of the 10⁴ grid (1000 … 1200 rpm, the 9 speeds of the grid there),
# at the rule's step for the whole grid (written out: the rule would give a larger one up to 1200 rpm).
grid "$G4" g4-ref15-low equilibrium 15 0.0001953125 "{ linspace = [1000, 1200, 9] }"
# The 1e-4 s check on every 4th speed of the 10⁴ grid (7 of 25; 1000 … 1600 rpm in steps of 100).
grid "$G4" g4-ref10-dt1e-4 equilibrium 10 1e-4 "{ linspace = [1000, 1600, 7] }"

ALL="ch6-ref10 ch6-ref15 ch6-ref10-periodic ch6-ref10-dt1e-4"
for start in equilibrium periodic; do for s in fixed4 fixed3 fixed2 adaptive; do ALL="$ALL ch6-$s-$start"; done; done
ALL="$ALL g4-ref10"
for start in equilibrium periodic; do for s in fixed4 fixed3 fixed2 adaptive; do ALL="$ALL g4-$s-$start"; done; done
ALL="$ALL g4-ref15 g4-ref10-periodic g4-ref10-dt1e-4"
ALL="$ALL ch6-fixed1.5-periodic ch6-adaptive2-periodic g4-fixed1.5-periodic g4-adaptive2-periodic"
echo "# $(date -u +%FT%TZ) $("$SWEEP" --version) backends ch6 $BACKEND_CH6, g4 $BACKEND_G4, $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)" | tee -a "$WORK/wall.txt"
[ "${GRIDS_ONLY:-}" = 1 ] && exit 0
for g in ${ONLY:-$ALL}; do
  rm -rf "$WORK/runs/$g"
  t0=$(date +%s.%N)
  # Exit 2: a finished run with infeasible instances (the 10⁴ grid has 1000 beyond full load).
  rc=0
  case $g in ch6-*) backend=$BACKEND_CH6 ;; *) backend=$BACKEND_G4 ;; esac
  "$SWEEP" run "$WORK/grids/$g.toml" --backend "$backend" --out "$WORK/runs/$g" --no-plots --format csv -q >/dev/null || rc=$?
  [ "$rc" -eq 0 ] || [ "$rc" -eq 2 ] || { echo "sweep run failed ($rc): $g" >&2; exit "$rc"; }
  printf '%s\t%s\twall %.1f s\tload %s\n' "$g" "$backend" "$(python3 -c "print($(date +%s.%N) - $t0)")" "$(cut -d' ' -f1 /proc/loadavg)" | tee -a "$WORK/wall.txt"
done
