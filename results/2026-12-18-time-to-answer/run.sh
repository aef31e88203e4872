#!/usr/bin/env bash
# Issue 16, "time to answer": before (the old defaults, written out: `step = 1e-4`, `settle = "fixed"`,
# `settle_s = 4`, `start = "equilibrium"`)
# against after (the grid with neither: today's defaults), alternated, on the same backend, on
# lavapipe (`--backend gpu`) and on the CPU f64 reference:
#   - grids/thesis-ch6.toml end to end (`sweep run`, plots included): wall time and instance-steps;
#   - a 10⁴-instance steady grid (grid1e4.toml here: 25 speeds × 25 slips × 16 loads, one batch):
#     the integration (the manifest's timings_s.integrate) and instance-steps.
# Meant for a quiet machine; prints one line per run and writes them to $WORK/time-to-answer.tsv.
#
#   results/2026-12-18-time-to-answer/run.sh                 # REPS=2 alternations, both backends
#   REPS=3 BACKENDS=gpu SWEEP=/path/to/sweep run.sh
#   WARMUP=0 run.sh                                          # no untimed first runs
#   CASES=steady-1e5 BACKENDS=gpu REPS=1 run.sh              # the 10⁵-instance grid (grid1e5.toml)
#   REP_FROM=2 REPS=2 ... run.sh                            # only the second alternation (after, before)
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
REPO=$(cd "$HERE/../.." && pwd)
SWEEP=${SWEEP:-$REPO/target/release/sweep}
WORK=${WORK:-/tmp/time-to-answer}
REPS=${REPS:-2}
BACKENDS=${BACKENDS:-"gpu cpu"}
CASES=${CASES:-"thesis-ch6 steady-1e4"}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/xdg-${USER:-$(id -un)}-time-to-answer}
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
mkdir -p "$WORK/grids"
ln -sfn "$REPO/vehicles" "$WORK/vehicles"
ln -sfn "$REPO/maps" "$WORK/maps"

# before: the old defaults written out (step 1e-4 s; 4 s fixed settle from the unpulsed equilibrium,
# the steady defaults until 2026-12-24); after: no step and no settle mode (today's defaults). The
# source grids must not set settle_s or start themselves (thesis-ch6 and grid1e4.toml do not).
variant() { # source-grid before|after
  local body
  body=$(sed -e '/^step = /d' "$1")
  if [ "$2" = before ]; then
    printf '%s\n' "$body" | sed -e 's/^\[sweep\]$/[sweep]\nstep = 1e-4/' \
      | awk -v old='settle = "fixed"\nsettle_s = 4\nstart = "equilibrium"' \
          '/^\[sweep.steady\]$/ {print; print old; seen=1; next} {print}
           END {if (!seen) print "\n[sweep.steady]\n" old}'
  else
    printf '%s\n' "$body"
  fi
}
for v in before after; do
  variant "$REPO/grids/thesis-ch6.toml" $v > "$WORK/grids/thesis-ch6-$v.toml"
  variant "$HERE/grid1e4.toml" $v > "$WORK/grids/steady-1e4-$v.toml"
  variant "$HERE/grid1e5.toml" $v > "$WORK/grids/steady-1e5-$v.toml"
done

steps() { # folder → total instance-steps: the manifest's counted work if it has it, else Σ(settle + window)/dt
  python3 - "$1" <<'PY'
import csv, json, sys
m = json.load(open(sys.argv[1] + "/manifest.json"))
def find(x):
    if isinstance(x, dict):
        for k, v in x.items():
            if k in ("instance_steps", "steps_total") and isinstance(v, (int, float)):
                return v
            r = find(v)
            if r is not None:
                return r
    if isinstance(x, list):
        vals = [find(v) for v in x]
        vals = [v for v in vals if v is not None]
        return sum(vals) if vals else None
counted = find(m.get("sessions"))
dt = m["step"]["dt_s"]
rows = [r for r in csv.DictReader(open(sys.argv[1] + "/metrics.csv")) if r["status"] == "completed"]
est = sum(float(r["settle_time_s"] or 0) + float(r["duration_s"]) for r in rows) / dt
print(f"{counted if counted is not None else est:.4g}\t{'counted' if counted is not None else 'from rows'}\tdt={dt:g}")
PY
}

one() { # case variant backend rep
  local grid=$WORK/grids/$1-$2.toml out=$WORK/runs/$1-$2-$3-$4 t0 t1 extra=()
  rm -rf "$out"
  [ "$1" != thesis-ch6 ] && extra=(--no-plots)
  t0=$(date +%s.%N)
  # Exit 2 is a finished run with instances that did not complete (the 10⁴ grid has infeasible
  # operating points beyond full load): a result, not a failure of the measurement.
  local rc=0
  "$SWEEP" run "$grid" --backend "$3" --out "$out" --format csv -q "${extra[@]}" >/dev/null || rc=$?
  [ "$rc" -eq 0 ] || [ "$rc" -eq 2 ] || { echo "sweep run failed ($rc): $grid" >&2; exit "$rc"; }
  t1=$(date +%s.%N)
  local integ
  integ=$(python3 -c "import json,sys; print(round(json.load(open(sys.argv[1]))['timings_s']['integrate'],2))" "$out/manifest.json")
  printf '%s\t%s\t%s\t%s\twall %.2f s\tintegrate %s s\tsteps %s\n' "$1" "$2" "$3" "$4" \
    "$(python3 -c "print($t1 - $t0)")" "$integ" "$(steps "$out")" | tee -a "$WORK/time-to-answer.tsv"
}

# Untimed first runs (WARMUP=1, the default): every case and variant once on the device, so that
# Mesa's shader cache holds their pipelines (a cold cache costs tens of seconds of LLVM compilation
# per pipeline layout on lavapipe, results/2026-12-24-fewlong/) and no side pays it alone.
if [ "${WARMUP:-1}" = 1 ] && [[ " $BACKENDS " == *" gpu "* ]]; then
  for case in $CASES; do
    # The 10⁵ grid's pipelines are the 10⁴ grid's (same scenario and windows): warm with the smaller.
    [ "$case" = steady-1e5 ] && case=steady-1e4
    for v in before after; do
      "$SWEEP" run "$WORK/grids/$case-$v.toml" --backend gpu --out "$WORK/runs/warmup-$case-$v" \
        --format csv -q --no-plots >/dev/null 2>&1 || true
    done
  done
fi
echo "# $(date -u +%FT%TZ) $("$SWEEP" --version) $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)" | tee -a "$WORK/time-to-answer.tsv"
for backend in $BACKENDS; do
  for case in $CASES; do
    for rep in $(seq "${REP_FROM:-1}" "$REPS"); do
      # Alternate which side goes first, so a drift of the machine's speed does not favour one.
      if [ $((rep % 2)) = 1 ]; then order="before after"; else order="after before"; fi
      for v in $order; do one "$case" "$v" "$backend" "$rep"; done
    done
  done
done
