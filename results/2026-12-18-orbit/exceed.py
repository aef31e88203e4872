"""How many completed instances of each run miss a target against a reference run, and how many of
those stick–slip (0 < stick_fraction < 1 in the reference).

python3 exceed.py RUNS_DIR REFERENCE RUN...
Targets: ΔF 1e-4, ΔN 0.5 %, 0.05 dB (the four order-2 levels), 0.05 rpm (mean slip and max slip error).
"""
import csv, sys
def load(p):
    return {tuple((k, x[k]) for k in x if k.startswith(('operating.', 'controller.'))): x
            for x in csv.DictReader(open(p)) if x['status'] == 'completed'}
runs, refname = sys.argv[1], sys.argv[2]
ref = load(f'{runs}/{refname}/metrics.csv')
lv = ['level_engine_db', 'level_input_db', 'level_diff_db', 'level_rim_db']
print('| run | instances | any target missed | of them stick–slip | ΔF > 1e-4 | ΔN > 0.5 % | > 0.05 dB | slip or slip error > 0.05 rpm |')
print('|---|---:|---:|---:|---:|---:|---:|---:|')
for name in sys.argv[3:]:
    run = load(f'{runs}/{name}/metrics.csv')
    n = miss = ss = 0; c = [0, 0, 0, 0]
    for k, y in run.items():
        x = ref.get(k)
        if x is None:
            continue
        n += 1
        f = lambda col, r: float(r[col])
        m = [abs(f('fuel_index', x) - f('fuel_index', y)) > 1e-4,
             abs(f('nvh_index', y) / f('nvh_index', x) - 1) > 0.005,
             max(abs(f(q, x) - f(q, y)) for q in lv) > 0.05,
             max(abs(f(q, x) - f(q, y)) for q in ['slip_mean_rpm', 'slip_err_max_rpm']) > 0.05]
        for i, b in enumerate(m):
            c[i] += b
        if any(m):
            miss += 1
            ss += 0.0 < f('stick_fraction', x) < 1.0
    print(f'| {name} | {n} | {miss} | {ss} | {c[0]} | {c[1]} | {c[2]} | {c[3]} |')
