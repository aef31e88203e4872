"""Per-revolution means of engine speed and slip from two `sweep trace --every 1` files.

python3 perrev.py EQUILIBRIUM.csv PERIODIC.csv OUT.csv

A revolution closes at the first sample past k·2π of the crank angle integrated from w_pump_rpm
(sample means, dt = 1e-4 s); the deviations printed are against the mean of the equilibrium run's
last 40 revolutions.
"""
import csv, math, sys
def perrev(path, dt=1e-4):
    r=csv.DictReader(open(path))
    th=0.0; out=[]; acc=[0,0,0,0]; 
    for x in r:
        wp=float(x['w_pump_rpm']); s=float(x['slip_rpm']); wt=float(x['w_turbine_rpm'])
        th+=wp*math.pi/30*dt
        acc[0]+=1; acc[1]+=wp; acc[2]+=s; acc[3]+=wt
        if th>=2*math.pi*(len(out)+1):
            out.append((float(x['t_s']), acc[1]/acc[0], acc[2]/acc[0], acc[3]/acc[0])); acc=[0,0,0,0]
    return out
if __name__=='__main__':
    a=perrev(sys.argv[1]); b=perrev(sys.argv[2])
    fa=a[-1]; 
    ref_s=sum(x[2] for x in a[-40:])/40; ref_w=sum(x[1] for x in a[-40:])/40
    print('ref (last 40 revs of equilibrium start): n',ref_w,'slip',ref_s)
    with open(sys.argv[3],'w') as f:
        f.write('revolution,t_end_s_equilibrium,mean_engine_rpm_equilibrium,mean_slip_rpm_equilibrium,t_end_s_periodic,mean_engine_rpm_periodic,mean_slip_rpm_periodic\n')
        for k,(x,y) in enumerate(zip(a,b)):
            f.write(f'{k+1},{x[0]:.4f},{x[1]:.4f},{x[2]:.4f},{y[0]:.4f},{y[1]:.4f},{y[2]:.4f}\n')
    for k in [0,1,2,3,5,8,12,16,20,30,40,60,80,100,120]:
        x,y=a[k],b[k]
        print(k+1, f'{x[0]:.3f}', f'eq: n {x[1]-ref_w:+.3f} slip {x[2]-ref_s:+.3f}', f'  per: n {y[1]-ref_w:+.3f} slip {y[2]-ref_s:+.3f}')
