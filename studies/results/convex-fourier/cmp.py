import csv,sys
run,tt=sys.argv[1],float(sys.argv[2])
sim=[r for r in csv.DictReader(open('/tmp/cx/sim/snapshots.csv')) if abs(float(r['t'])-tt)<1e-9]
p=list(csv.DictReader(open(run)))
xs=[float(r['x']) for r in sim]
for r in p:
    x=float(r['x']); i=min(range(len(xs)),key=lambda j:abs(xs[j]-x))
    s=sim[i]
    print(f"x={x:5.2f} h={float(r['h']):7.4f} hs={float(s['h']):7.4f}  u={float(r['u']):7.3f} us={float(s['u']):7.3f} ux={float(r['dx(u)']):7.3f} k={float(r['k']):5.2f} mom={float(r['momentum']):8.4f} mass={float(r['mass']):8.4f}")
