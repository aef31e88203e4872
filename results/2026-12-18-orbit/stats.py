"""Instance-steps, settling times and metric differences of the runs of run.sh.

python3 stats.py RUNS_DIR PREFIX [REFERENCE]   (PREFIX ch6 or g4; the reference run, default
PREFIX-fixed-equilibrium: the fixed 4 s settle from the equilibrium)

Instance-steps are Σ(settle_time_s + duration_s)/dt over the completed rows. Differences against
the fixed 4 s settle from the equilibrium: ΔF, relative ΔN (%), Δ dB over the four order-2 level columns
and, floored, over the order-level columns, Δ mean slip and Δ max per-revolution slip error (rpm).
"""
import csv, math, sys

DT = 1e-4

def floored(level_db):
    # A 1e-2 deg/s floor on the amplitude (−40 dB), as tests/gpu_vs_cpu.rs: order levels far below
    # it (order 1 of a balanced I4 is ~−100 dB) are rounding and would dominate the maximum.
    return 20 * math.log10(10 ** (level_db / 20) + 1e-2)

def load(path):
    rows = list(csv.DictReader(open(path)))
    key = lambda x: tuple((k, x[k]) for k in x if k.startswith(('operating.', 'controller.')))
    return {key(x): x for x in rows}

def main(runs, prefix, reference):
    ref = load(f'{runs}/{reference}/metrics.csv')
    cols = list(next(iter(ref.values())))
    main4 = ['level_engine_db', 'level_input_db', 'level_diff_db', 'level_rim_db']
    orders = [c for c in cols if c.startswith('level_') and c.endswith('_db') and c not in main4]
    print(f'| run | completed | instance-steps | mean / max settling (s) | unsettled at the bound | ΔF | ΔN (%) | Δ level, 4 locations (dB) | Δ order levels (dB, floored) | Δ mean slip (rpm) | Δ max slip error (rpm) |')
    print('|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|')
    for name in ['fixed-equilibrium', 'fixed-periodic', 'adaptive-equilibrium', 'adaptive-periodic',
                 'fixed10-equilibrium', 'fixed2-equilibrium', 'fixed1-equilibrium', 'fixed2-periodic',
                 'fixed1-periodic']:
        try:
            run = load(f'{runs}/{prefix}-{name}/metrics.csv')
        except FileNotFoundError:
            continue
        steps = 0.0; settle = []; unsettled = 0; done = 0
        worst = dict(dF=0.0, dN=0.0, dlev=0.0, dord=0.0, dslip=0.0, derr=0.0)
        for k, y in run.items():
            if y['status'] != 'completed':
                continue
            done += 1
            t = float(y['settle_time_s'])
            steps += (t + float(y['duration_s'])) / DT
            settle.append(t)
            unsettled += y.get('settled') == 'false'
            x = ref.get(k)
            if x is None or x['status'] != 'completed':
                continue
            f = lambda c, r: float(r[c])
            d = dict(dF=abs(f('fuel_index', x) - f('fuel_index', y)),
                     dN=abs(f('nvh_index', y) / f('nvh_index', x) - 1) * 100,
                     dlev=max(abs(f(c, x) - f(c, y)) for c in main4),
                     dord=max(abs(floored(f(c, x)) - floored(f(c, y))) for c in orders),
                     dslip=abs(f('slip_mean_rpm', x) - f('slip_mean_rpm', y)),
                     derr=abs(f('slip_err_max_rpm', x) - f('slip_err_max_rpm', y)))
            for c in d:
                worst[c] = max(worst[c], d[c])
        print(f'| {prefix}-{name} | {done} | {steps:.4g} | {sum(settle)/len(settle):.2f} / {max(settle):.2f} | {unsettled} '
              f'| {worst["dF"]:.2g} | {worst["dN"]:.3g} | {worst["dlev"]:.3g} | {worst["dord"]:.3g} | {worst["dslip"]:.2g} | {worst["derr"]:.2g} |')

main(sys.argv[1], sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else f'{sys.argv[2]}-fixed-equilibrium')
