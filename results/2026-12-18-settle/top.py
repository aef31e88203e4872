# Rows of two steady runs (same grid, FIXED then ADAPTIVE settling) sorted by their largest total-level
# difference, with the adaptive run's settling time, flag, stick and end-stop fractions; then how many
# rows exceed 0.05 / 0.03 dB.   python3 top.py FIXED/metrics.csv ADAPTIVE/metrics.csv [N]
import csv,sys
def load(p):
    r=list(csv.DictReader(open(p)))
    return {tuple(x[k] for k in x if k.startswith(('operating.','controller.'))):x for x in r}
a=load(sys.argv[1]); b=load(sys.argv[2])
L=['level_engine_db','level_input_db','level_diff_db','level_rim_db']
rows=[]
for k in a:
    x,y=a[k],b[k]
    if x['status']!='completed' or y['status']!='completed': continue
    f=lambda c,r: float(r[c])
    dl=max(abs(f(c,x)-f(c,y)) for c in L)
    dn=abs(f('nvh_index',y)/f('nvh_index',x)-1)*100
    df=abs(f('fuel_index',y)-f('fuel_index',x))
    rows.append((dl,dn,df,k,y['settle_time_s'],y['settled'],y['stick_fraction'],y['end_stop_fraction'],x['slip_mean_rpm']))
rows.sort(reverse=True)
n=int(sys.argv[3]) if len(sys.argv)>3 else 25
for r in rows[:n]: print('%.4f %.3f %.1e'%r[:3], r[3], 'settle',r[4],r[5],'stick',r[6],'stop',r[7],'slip',r[8])
import collections
print('over 0.05dB:',sum(r[0]>0.05 for r in rows),'over 0.03:',sum(r[0]>0.03 for r in rows), 'dN>0.25%:',sum(r[1]>0.25 for r in rows))
print('among >0.03 settled flag:',collections.Counter(r[5] for r in rows if r[0]>0.03))
