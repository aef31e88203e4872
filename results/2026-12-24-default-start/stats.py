"""The tables of README.md from the runs of run.sh.

python3 stats.py RUNS_DIR PREFIX      (PREFIX ch6 or g4)

Every run is compared row by row (the operating and controller values) with PREFIX-ref10, the
converged reference (10 s fixed from the equilibrium). Instance-steps are the manifest's counted
work (settling + measuring, over the finished instances). Targets: ΔF 1e-4, ΔN 0.5 %, 0.05 dB (the
four order-2-weighted level columns), 0.05 rpm (mean slip and max per-revolution slip error).

A target is *reproducible* on an instance when the reference's own checks agree with it within
the target: ref15 (5 s more settling: is the reference converged?), ref10-periodic (the same 10 s
from another start: does the state forget where it started?) and, where run, ref10-dt1e-4 (a
finer step). Where they disagree, the metric depends on which stretch of a non-periodic (stick–slip)
motion is measured, and no start or settle can meet the target there: such misses are counted
apart ("irreproducible").
"""
import csv, json, math, os, sys

LEVELS = ['level_engine_db', 'level_input_db', 'level_diff_db', 'level_rim_db']
TARGETS = ('ΔF > 1e-4', 'ΔN > 0.5 %', '> 0.05 dB', 'slip or slip error > 0.05 rpm')


def floored(level_db):
    # A 1e-2 deg/s floor on the amplitude (−40 dB), as tests/gpu_vs_cpu.rs: order levels far below
    # it (order 1 of a balanced I4 is ~−100 dB) are rounding and would dominate the maximum.
    return 20 * math.log10(10 ** (level_db / 20) + 1e-2)


def key(row):
    return tuple((k, row[k]) for k in row if k.startswith(('operating.', 'controller.')))


def load(runs, name):
    path = f'{runs}/{name}'
    if not os.path.exists(f'{path}/metrics.csv'):
        return None
    rows = {key(x): x for x in csv.DictReader(open(f'{path}/metrics.csv')) if x['status'] == 'completed'}
    m = json.load(open(f'{path}/manifest.json'))
    s = m['instance_steps']['sum']
    return dict(rows=rows, steps=s['settling'] + s['measuring'], dt=m['step']['dt_s'])


def diffs(x, y, orders):
    f = lambda c, r: float(r[c])
    return dict(dF=abs(f('fuel_index', x) - f('fuel_index', y)),
                dN=abs(f('nvh_index', y) / f('nvh_index', x) - 1) * 100,
                dlev=max(abs(f(c, x) - f(c, y)) for c in LEVELS),
                dord=max(abs(floored(f(c, x)) - floored(f(c, y))) for c in orders),
                dslip=abs(f('slip_mean_rpm', x) - f('slip_mean_rpm', y)),
                derr=abs(f('slip_err_max_rpm', x) - f('slip_err_max_rpm', y)))


def missed(d):
    return [d['dF'] > 1e-4, d['dN'] > 0.5, d['dlev'] > 0.05, max(d['dslip'], d['derr']) > 0.05]


def main(runs, prefix):
    ref = load(runs, f'{prefix}-ref10')
    cols = list(next(iter(ref['rows'].values())))
    orders = [c for c in cols if c.startswith('level_') and c.endswith('_db') and c not in LEVELS]
    checks = [c for c in ('ref15', 'ref15-low', 'ref10-periodic', 'ref10-dt1e-4') if load(runs, f'{prefix}-{c}')]
    irreproducible = set()
    for c in checks:
        run = load(runs, f'{prefix}-{c}')
        for k, y in run['rows'].items():
            if k in ref['rows'] and any(missed(diffs(ref['rows'][k], y, orders))):
                irreproducible.add(k)
    # `before`: the time-to-answer run's "before" folder linked in (4 s from the equilibrium at
    # dt = 1e-4 s: the old defaults), if there.
    names = ['before'] + [f'fixed{s}-{st}' for st in ('equilibrium', 'periodic') for s in (4, 3, 2)]
    names += ['fixed1.5-periodic', 'adaptive-equilibrium', 'adaptive-periodic', 'adaptive2-periodic', 'ref15', 'ref15-low', 'ref10-periodic', 'ref10-dt1e-4', 'ref10']
    print(f'Against {prefix}-ref10 (dt {ref["dt"]:.4g} s); {len(irreproducible)} of {len(ref["rows"])} '
          f'completed instances irreproducible (a check of the reference misses a target there: {", ".join(checks)}).\n')
    print('| run | dt (s) | completed | instance-steps | fewer than before | mean / max settling (s) | unsettled at the bound | ΔF | ΔN (%) | Δ level, 4 locations (dB) | Δ order levels (dB, floored) | Δ mean slip (rpm) | Δ max slip error (rpm) |')
    print('|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|')
    base = load(runs, f'{prefix}-before')
    miss_rows = []
    for name in names:
        run = load(runs, f'{prefix}-{name}')
        if run is None:
            continue
        settle, unsettled = [], 0
        worst = dict(dF=0.0, dN=0.0, dlev=0.0, dord=0.0, dslip=0.0, derr=0.0)
        n = miss = miss_repro = stick = 0
        per = [0, 0, 0, 0]
        for k, y in run['rows'].items():
            settle.append(float(y['settle_time_s']))
            unsettled += y.get('settled') == 'false'
            x = ref['rows'].get(k)
            if x is None:
                continue
            n += 1
            d = diffs(x, y, orders)
            for c in d:
                worst[c] = max(worst[c], d[c])
            m = missed(d)
            for i, b in enumerate(m):
                per[i] += b
            if any(m):
                miss += 1
                stick += 0.0 < float(x['stick_fraction']) < 1.0
                miss_repro += k not in irreproducible
        ratio = f'{base["steps"] / run["steps"]:.2f}×' if base else '–'
        print(f'| {name} | {run["dt"]:.4g} | {len(run["rows"])} | {run["steps"]:.4g} | {ratio} | {sum(settle)/len(settle):.2f} / {max(settle):.2f} | {unsettled} '
              f'| {worst["dF"]:.2g} | {worst["dN"]:.3g} | {worst["dlev"]:.3g} | {worst["dord"]:.3g} | {worst["dslip"]:.2g} | {worst["derr"]:.2g} |')
        if name != 'ref10':
            miss_rows.append(f'| {name} | {n} | {miss} | {stick} | {miss_repro} | ' + ' | '.join(map(str, per)) + ' |')
    print('\nInstances that miss a target against the reference:\n')
    print('| run | instances | any target missed | of them stick–slip | of them reproducible | ' + ' | '.join(TARGETS) + ' |')
    print('|---|---:|---:|---:|---:|---:|---:|---:|---:|')
    print('\n'.join(miss_rows))


main(sys.argv[1], sys.argv[2])
