#!/usr/bin/env bash
# Issue 16 item 3: the metrics of the shipped grids and vehicles against the step, on the CPU f64
# reference, against a converged reference run at dt = 2.5e-5 s (itself checked against 1.25e-5 s on
# a subsample: quick, damper-endstops, ramp).
#
#   results/2026-12-18-step-accuracy/sweep-dt.sh            # runs everything missing, then the table
#   SWEEP=/path/to/sweep WORK=/tmp/x sweep-dt.sh            # another binary / scratch folder
#   ONLY="quick ramp" sweep-dt.sh                           # some cases only
#   DTS=auto AUTO_LABEL=auto-new SWEEP=… sweep-dt.sh         # another binary's automatic step, beside
#                                                            # the first one's (runs/<case>/auto-new)
#
# Every case is a copy of a shipped grid under $WORK/grids/ (so `../vehicles` and `../maps` resolve
# through symlinks) with its `step = …` line replaced; nothing else changes. Runs already present
# (a complete metrics.csv) are kept, so the script resumes. The table is printed by compare.py.
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
REPO=$(cd "$HERE/../.." && pwd)
SWEEP=${SWEEP:-$REPO/target/release/sweep}
WORK=${WORK:-/tmp/step-accuracy}
DTS=${DTS:-"2.5e-5 1e-4 1.6e-4 2e-4 2.5e-4 3.2e-4 auto"}
CHECK_DT=1.25e-5
CHECK_CASES="quick damper-endstops ramp"
GRIDS="quick thesis-ch6 ramp ramp-slips damper-endstops slip-map-2d damper-design converter-model own-vehicle"
VEHICLES="thesis-4th thesis-5th thesis-6-inertia suzuki-jimny-4at"
CASES=${ONLY:-"$GRIDS $(for v in $VEHICLES; do printf 'vehicle-%s ' "$v"; done)"}

mkdir -p "$WORK/grids" "$WORK/runs"
ln -sfn "$REPO/vehicles" "$WORK/vehicles"
ln -sfn "$REPO/maps" "$WORK/maps"

# The grid text of a case, with `step = STEP` (STEP a number or "auto").
case_text() {
  local case=$1 step=$2
  case $case in
    ramp-slips) # the ramp with its slip in [axes], as grids/ramp.toml's comment suggests
      sed -e 's/^"controller.slip_rpm" = 50$//' "$REPO/grids/ramp.toml"
      printf '\n[axes]\n"controller.slip_rpm" = [0, 10, 20, 30, 40, 50]\n' ;;
    vehicle-*) # each shipped vehicle at three speeds × four slips, the vehicle's own load
      printf '[sweep]\nname = "%s"\nscenario = "steady"\nstep = 1e-4\nvehicle = "../vehicles/%s.toml"\n' \
        "$case" "${case#vehicle-}"
      printf '[axes]\n"operating.speed_rpm" = [1100, 1250, 1400]\n"controller.slip_rpm" = [0, 10, 30, 60]\n' ;;
    *) cat "$REPO/grids/$case.toml" ;;
  esac | if [ "$step" = auto ]; then sed -e 's/^step = .*/step = "auto"/'; else sed -e "s/^step = .*/step = $step/"; fi
}

run_case() {
  local case=$1 step=$2
  local grid=$WORK/grids/$case-$step.toml out=$WORK/runs/$case/$step
  [ "$step" = auto ] && out=$WORK/runs/$case/${AUTO_LABEL:-auto}
  [ -s "$out/metrics.csv" ] && grep -q '"state": *"complete"' "$out/manifest.json" 2>/dev/null && return 0
  case_text "$case" "$step" > "$grid"
  grep -q "^step = " "$grid" || { echo "no step line in $grid" >&2; exit 1; }
  rm -rf "$out"; mkdir -p "$(dirname "$out")"
  echo "$(date +%T) $case dt=$step" >&2
  # A run with infeasible or failed instances exits non-zero; its folder is still complete.
  "$SWEEP" run "$grid" --backend cpu --out "$out" --no-plots --format csv -q >/dev/null || true
  grep -q '"state": *"complete"' "$out/manifest.json" || { echo "$case dt=$step did not complete" >&2; exit 1; }
}

for case in $CASES; do
  for dt in $DTS; do run_case "$case" "$dt"; done
  case " $CHECK_CASES " in *" $case "*) run_case "$case" "$CHECK_DT" ;; esac
done
python3 "$HERE/compare.py" "$WORK/runs" $CASES
