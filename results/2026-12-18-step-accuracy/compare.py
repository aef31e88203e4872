"""The table of sweep-dt.sh: each case's metrics at every step against its reference (dt = 2.5e-5 s),
and the reference against 1.25e-5 s where that was run.

    python3 compare.py RUNS_DIR CASE...

Rows are matched by their axis values and window (instance ids include the step). Per case and
step: the worst and the 99th percentile over the matched rows of |ΔF|, |ΔN|/N (%), |Δ level| (dB)
over the four total level columns and, separately, over the order-level columns within
40 dB of their location's total level, |Δ max
per-revolution slip error| and |Δ mean slip| (rpm); and the rows whose status differs from the
reference's or is not `completed` (failures)."""
import csv, json, math, os, sys

TARGETS = {"dF": 1e-4, "dN%": 0.5, "dL": 0.05, "dLo": 0.05, "dErr": 0.05, "dSlip": 0.05}
REF, CHECK = "2.5e-5", "1.25e-5"
ORDER_FLOOR_DB = 40.0
TOTAL_LEVELS = ["level_engine_db", "level_input_db", "level_diff_db", "level_rim_db"]


def load(folder):
    rows = list(csv.DictReader(open(os.path.join(folder, "metrics.csv"))))
    cols = list(rows[0].keys()) if rows else []
    axes = cols[1:cols.index("window")] + ["window"]
    dt = json.load(open(os.path.join(folder, "manifest.json")))["step"]["dt_s"]
    return {tuple(r[c] for c in axes): r for r in rows}, cols, dt


def diffs(x, y, cols):
    f = lambda r, c: float(r[c])
    orders = [c for c in cols if c.startswith("level_") and "_o" in c and c.endswith("_db")]
    # An order level counts where it carries at least 1 % of its location's amplitude (within
    # ORDER_FLOOR_DB of the total level): a non-excited order (order 1 of the four-cylinder engine
    # sits 80-120 dB below the total) is numerical noise whose dB value moves by tenths, and an
    # order 40-60 dB below it moves by up to 0.2 dB at dt = 2e-4 (README.md) without changing the level.
    total = lambda c: c.split("_o")[0] + "_db"
    orders = [c for c in orders if f(y, c) >= f(y, total(c)) - ORDER_FLOOR_DB]
    return {
        "dF": abs(f(x, "fuel_index") - f(y, "fuel_index")),
        "dN%": abs(f(x, "nvh_index") / f(y, "nvh_index") - 1) * 100,
        "dL": max(abs(f(x, c) - f(y, c)) for c in TOTAL_LEVELS),
        "dLo": max((abs(f(x, c) - f(y, c)) for c in orders), default=0.0),
        "dErr": abs(f(x, "slip_err_max_rpm") - f(y, "slip_err_max_rpm")),
        "dSlip": abs(f(x, "slip_mean_rpm") - f(y, "slip_mean_rpm")),
    }


def p99(v):
    v = sorted(v)
    return v[max(0, math.ceil(0.99 * len(v)) - 1)] if v else float("nan")


def steps_in(base):
    """The runs of a case other than the reference: fixed steps by size, then the automatic ones
    (`auto`, and any `auto-*` label sweep-dt.sh was given)."""
    names = [n for n in os.listdir(base) if n not in (REF, CHECK)]
    fixed = sorted((n for n in names if not n.startswith("auto")), key=float)
    return fixed + sorted(n for n in names if n.startswith("auto")) + [CHECK]


def compare(a, ref, keep=lambda y: True):
    (ra, cols, _), (rr, _, _) = a, ref
    d, fail, worst_key = {k: [] for k in TARGETS}, [], {}
    for key, y in rr.items():
        if not keep(y):
            continue
        x = ra.get(key)
        if x is None or x["status"] != y["status"] or x["status"] != "completed":
            if x is None or x["status"] != y["status"]:
                fail.append((key, x and x["status"], y["status"]))
            continue
        for k, v in diffs(x, y, cols).items():
            if not d[k] or v > max(d[k]):
                worst_key[k] = key
            d[k].append(v)
    return d, fail, worst_key


def fmt(k, v):
    return f"{v:.2e}" if k == "dF" else f"{v:.4f}"


def main():
    runs, cases = sys.argv[1], sys.argv[2:]
    print("| case | dt (s) | rows | ΔF worst / p99 | ΔN % worst / p99 | Δ level dB worst / p99 | Δ order level dB worst / p99 | Δ max slip err rpm worst / p99 | Δ mean slip rpm worst / p99 | status changes | within targets |")
    print("|---|---|---:|---|---|---|---|---|---|---:|---|")
    worst_rows = []
    for case in cases:
        base = os.path.join(runs, case)
        ref = load(os.path.join(base, REF))
        # Instances whose damper reaches its end stops are reported apart as well (README.md).
        contact = lambda y: float(y["end_stop_fraction"] or 0) > 0
        subsets = [("", lambda y: True)]
        if any(contact(y) for y in ref[0].values()):
            subsets += [(" (no end-stop contact)", lambda y: not contact(y)),
                        (" (end-stop contact)", contact)]
        for name, keep in subsets:
          for step in steps_in(base):
            folder = os.path.join(base, step)
            if not os.path.exists(os.path.join(folder, "metrics.csv")):
                continue
            a = load(folder)
            # The check compares the reference against the finer step.
            d, fail, wk = compare(ref, a, keep) if step == CHECK else compare(a, ref, keep)
            ok = all(max(d[k], default=0) <= t for k, t in TARGETS.items()) and not fail
            label = f"{a[2]:.3g} ({step})" if step.startswith("auto") else (f"ref {REF} vs {step}" if step == CHECK else step)
            cells = " | ".join(f"{fmt(k, max(d[k], default=0))} / {fmt(k, p99(d[k]))}" for k in TARGETS)
            n = len(d["dF"])
            print(f"| {case}{name} | {label} | {n} | {cells} | {len(fail)} | {'yes' if ok else 'no'} |")
            if name:
                continue
            for f in fail[:3]:
                worst_rows.append(f"{case} {label}: status {f[1]} vs reference {f[2]} at {f[0]}")
            for k in TARGETS:
                if d[k] and max(d[k]) > TARGETS[k]:
                    worst_rows.append(f"{case} {label}: worst {k} {fmt(k, max(d[k]))} at {wk[k]}")
    if worst_rows:
        print("\nOver a target, or a status change (axis values, window):\n")
        for w in worst_rows:
            print("- " + w)


if __name__ == "__main__":
    main()
