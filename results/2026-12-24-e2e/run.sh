#!/usr/bin/env bash
# Issue 16, "what it must show" 3: `sweep run grids/thesis-ch6.toml` end to end, phase by phase,
# "before" (BEFORE: a binary built from the commit before this change) against "after" (AFTER:
# this tree's build), alternated, on lavapipe (`--backend gpu`) and the CPU f64 reference.
# Each run: wall, user and sys time of the whole command (/usr/bin/time -v), and the phases the
# manifest records (timings_s; after_run_s where the binary writes it). Then the results files of
# the two binaries are compared with cmp (metrics.csv, pareto.csv, slip_table.*, closed_loop*.csv).
#
#   BEFORE=/path/to/sweep-before results/2026-12-24-e2e/run.sh          # REPS=3, both backends
#   REPS=5 BACKENDS=gpu WARMUP=0 BEFORE=… AFTER=… WORK=/tmp/e2e run.sh   # WARMUP=0: no untimed first runs
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
REPO=$(cd "$HERE/../.." && pwd)
AFTER=${AFTER:-$REPO/target/release/sweep}
BEFORE=${BEFORE:?set BEFORE to a sweep binary built from the commit before (e.g. git worktree add /tmp/b eca5f1c && cargo build --release there)}
WORK=${WORK:-/tmp/e2e}
REPS=${REPS:-3}
BACKENDS=${BACKENDS:-"gpu cpu"}
GRID=${GRID:-$REPO/grids/thesis-ch6.toml}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/xdg-${USER:-$(id -un)}-e2e}
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
export CI=true
rm -rf "$WORK" && mkdir -p "$WORK"
TSV=$WORK/e2e.tsv
printf '# %s; before %s; after %s; %s cores; load %s\n' "$(date -u +%FT%TZ)" \
  "$("$BEFORE" --version | head -1)" "$("$AFTER" --version | head -1)" "$(nproc)" \
  "$(cut -d' ' -f1-3 /proc/loadavg)" > "$TSV"
printf 'backend\tbinary\trep\twall_s\tuser_s\tsys_s\tstep\tplan\tdevice\tdevice_wait\tprepare\tintegrate\twrite\tfinalize\ttable\tclosed_loop\tplots\tplots_wait\tload\n' >> "$TSV"

one() { # backend before|after rep
  local bin out log
  bin=$([ "$2" = before ] && echo "$BEFORE" || echo "$AFTER")
  out=$WORK/$1-$2-$3
  log=$WORK/$1-$2-$3.time
  # Exit 2 (some instance did not complete) is a finished run.
  /usr/bin/time -v "$bin" run "$GRID" --out "$out" --backend "$1" -q >"$out.stdout" 2>"$log" || [ $? -eq 2 ]
  python3 - "$out" "$log" "$1" "$2" "$3" >> "$TSV" <<'PY'
import json, re, sys
out, log, backend, binary, rep = sys.argv[1:]
t = open(log).read()
def grab(k):
    return re.search(re.escape(k) + r":\s*(\S+)", t).group(1)
w = grab("Elapsed (wall clock) time (h:mm:ss or m:ss)").split(":")
wall = sum(float(x) * 60 ** i for i, x in enumerate(reversed(w)))
m = json.load(open(out + "/manifest.json"))
ts = m["timings_s"]
a = m.get("after_run_s") or {}
p = (m.get("plots") or {}).get("timings_s", {})
f = lambda v: "" if v is None else f"{v:.3f}"
load = open("/proc/loadavg").read().split()[0]
cells = [backend, binary, rep, f(wall), grab("User time (seconds)"), grab("System time (seconds)")]
cells += [f(ts.get(k)) for k in ("step", "plan", "device", "device_wait", "prepare", "integrate", "write", "finalize")]
cells += [f(a.get("table")), f(a.get("closed_loop")), f(a.get("plots", p.get("total"))), f(a.get("plots_wait")), load]
print("\t".join(cells))
PY
  tail -1 "$TSV"
}

# Untimed first runs (WARMUP=1): Mesa's shader cache warm for both binaries (a cold cache costs
# about 100 s of CPU in lavapipe's shader compiler; see README.md).
if [ "${WARMUP:-1}" = 1 ]; then
  for b in $BACKENDS; do
    "$BEFORE" run "$GRID" --out "$WORK/warmup-$b-before" --backend "$b" -q >/dev/null 2>&1 || true
    "$AFTER" run "$GRID" --out "$WORK/warmup-$b-after" --backend "$b" -q >/dev/null 2>&1 || true
  done
fi
for rep in $(seq 1 "$REPS"); do
  for b in $BACKENDS; do
    # Alternate which binary goes first.
    if [ $((rep % 2)) -eq 1 ]; then order="before after"; else order="after before"; fi
    for v in $order; do one "$b" "$v" "$rep"; done
  done
done

echo "== byte comparison (rep 1), before vs after"
for b in $BACKENDS; do
  for f in metrics.csv pareto.csv slip_table.csv slip_table.json slip_table_matrix.csv closed_loop.csv closed_loop_tip_in.csv; do
    x=$WORK/$b-before-1/$f; y=$WORK/$b-after-1/$f
    if [ -e "$x" ] || [ -e "$y" ]; then
      if cmp -s "$x" "$y"; then echo "$b $f identical"; else echo "$b $f DIFFERS"; fi
    fi
  done
  for f in $(cd "$WORK/$b-before-1/plots" && ls *.png); do
    cmp -s "$WORK/$b-before-1/plots/$f" "$WORK/$b-after-1/plots/$f" || echo "$b plots/$f differs"
  done
done

echo "== medians over $REPS reps (s)"
python3 - "$TSV" <<'PY'
import csv, statistics, sys
rows = list(csv.DictReader((l for l in open(sys.argv[1]) if not l.startswith("#")), delimiter="\t"))
cols = ["wall_s", "user_s", "sys_s", "step", "plan", "device", "device_wait", "prepare", "integrate",
        "write", "finalize", "table", "closed_loop", "plots", "plots_wait"]
keys = sorted({(r["backend"], r["binary"]) for r in rows}, key=lambda k: (k[0], k[1] != "before"))
print("| phase | " + " | ".join(f"{b} {v}" for b, v in keys) + " |")
print("|---|" + "---:|" * len(keys))
for c in cols:
    cells = []
    for k in keys:
        vals = [float(r[c]) for r in rows if (r["backend"], r["binary"]) == k and r[c] != ""]
        cells.append(f"{statistics.median(vals):.3f}" if vals else "—")
    print(f"| {c} | " + " | ".join(cells) + " |")
PY
