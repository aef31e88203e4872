#!/bin/bash
# usage (repository root): results/2026-12-18-devprof/jitdump.sh SHADERDIR OUTPREFIX — runs `sweep bench`, dumps the JIT code mappings of lavapipe to OUTPREFIX.N.bin (SHADERDIR is read only with the uncommitted SWEEP_PROFILE_SHADERS patch of the README; BIN overrides the binary)
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/xdg-$USER-$(basename $PWD)}; mkdir -p $XDG_RUNTIME_DIR; chmod 700 $XDG_RUNTIME_DIR
SWEEP_PROFILE_SHADERS=$1 ${BIN:-target/release/sweep} bench --instances 1e4 --steps 6000 --cpu-max 1 -q >/dev/null 2>&1 &
pid=$!
# Wait for an executable anonymous mapping over 64 KiB (python, not awk: Debian's mawk has no strtonum).
for i in $(seq 60); do sleep 2; python3 -c 'import sys
for l in open(f"/proc/{sys.argv[1]}/maps"):
    f = l.split()
    if "x" in f[1] and len(f) < 6:
        a, b = (int(v, 16) for v in f[0].split("-"))
        if b - a > 65536: sys.exit(0)
sys.exit(1)' $pid && break; done
sleep 1
gdb -p $pid -batch -ex "info proc mappings" 2>/dev/null > $2.maps
# anonymous executable mappings
awk '$NF ~ /^0x/ || NF==4 {print}' $2.maps > /dev/null
python3 - "$2" "$pid" <<'PY'
import sys,re,subprocess
pre,pid=sys.argv[1],sys.argv[2]
# read /proc/pid/maps for r-x anonymous
maps=open(f'/proc/{pid}/maps').read().splitlines()
cmds=[]
for l in maps:
    f=l.split()
    if 'x' in f[1] and len(f)<6:
        a,b=f[0].split('-'); cmds.append((int(a,16),int(b,16)))
print(cmds)
args=[]
for i,(a,b) in enumerate(cmds):
    args+=['-ex',f'dump binary memory {pre}.{i}.bin {a:#x} {b:#x}']
subprocess.run(['gdb','-p',pid,'-batch']+args,capture_output=True)
open(pre+'.ranges','w').write('\n'.join(f'{a:#x} {b:#x}' for a,b in cmds))
PY
kill $pid
