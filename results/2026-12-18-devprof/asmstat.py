import sys,re,subprocess
def stats(ins):
    st=sum(1 for _,l in ins if re.search(r'%[xy]mm\d+,(-?0x[0-9a-f]+)?\(%r(sp|bp)',l))
    ld=sum(1 for _,l in ins if re.search(r'\(%r(sp|bp)[^)]*\),%[xy]mm',l))
    mem=sum(1 for _,l in ins if re.search(r'\(%r(sp|bp)',l))
    vec=sum(1 for _,l in ins if re.search(r'\tv[a-z0-9]+ ',l))
    return f'instructions {len(ins)}, vector {vec}, stack-touching {mem} (vector stores {st}, loads {ld})'
for pre in sys.argv[1:]:
    asm=subprocess.run(['objdump','-D','-b','binary','-m','i386:x86-64',pre+'.0.bin'],capture_output=True,text=True).stdout.splitlines()
    ins=[]
    for l in asm:
        m=re.match(r'\s+([0-9a-f]+):\t[^\t]*\t(\S.*)',l)
        if m and not m.group(2).startswith('(bad)'): ins.append((int(m.group(1),16),l))
    loops=[]
    for a,l in ins:
        m=re.search(r'\tj[a-z]+ +0x([0-9a-f]+)',l)
        if m and int(m.group(1),16)<a-200: loops.append((int(m.group(1),16),a))
    inner=min(loops,key=lambda r:r[1]-r[0])
    body=[x for x in ins if inner[0]<=x[0]<=inner[1]]
    frame=[m.group(1) for _,l in ins for m in [re.search(r'sub +\$0x([0-9a-f]+),%rsp',l)] if m]
    print(f'{pre}: all: {stats(ins)}; frame 0x{frame[-1]} bytes')
    print(f'{pre}: step loop [{inner[0]:#x},{inner[1]:#x}]: {stats(body)}')
