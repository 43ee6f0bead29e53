# Replays heading_probe.rs rows (CSV files as arguments) with Euler-angle heading rates:
# the yaw rate alone (naive), with the true tilt (euler_oracle), the accelerometer tilt,
# a complementary-filtered tilt; B selects the bias column (tb: the true one).
# docs/experiments.md, 2026-12-22.
import csv, math, sys
D=math.pi/180
def wrap(a): return (a+math.pi)%(2*math.pi)-math.pi
def load(f):
    rows=list(csv.DictReader(open(f)))
    return [{k:float(v) for k,v in r.items()} for r in rows]
def tilt_of_q(r):
    x,y,z,w=r['qx'],r['qy'],r['qz'],r['qw']
    roll=math.atan2(2*(w*x+y*z),1-2*(x*x+y*y))
    pitch=math.asin(max(-1,min(1,2*(w*y-z*x))))
    return roll,pitch
B='tb'
def run(f, alpha=0.98):
    R=load(f)
    R=R[1:]  # first row holds the settle
    T=0.1
    h0=R[0]['true']; 
    est={'naive':0,'euler_oracle':0,'euler_acc':0,'euler_cf':0}
    phi_cf=None; th_cf=None
    errs={k:[] for k in est}
    prev_true=h0; tru=0
    for r in R:
        n=max(r['n'],1)
        wx=(r['sx']/n-r[B+'x'])/131*D; wy=(r['sy']/n-r[B+'y'])/131*D; wz=(r['sz']/n-r[B+'z'])/131*D
        est['naive']+=wz*T
        ro,po=tilt_of_q(r)
        est['euler_oracle']+=(wy*math.sin(ro)+wz*math.cos(ro))/math.cos(po)*T
        ax,ay,az=r['ax'],r['ay'],r['az']
        ra=math.atan2(ay,az); pa=math.atan2(-ax,math.hypot(ay,az))
        est['euler_acc']+=(wy*math.sin(ra)+wz*math.cos(ra))/math.cos(pa)*T
        if phi_cf is None: phi_cf,th_cf=ra,pa
        else:
            # euler rates for roll/pitch
            phidot=wx+(wy*math.sin(phi_cf)+wz*math.cos(phi_cf))*math.tan(th_cf)
            thdot=wy*math.cos(phi_cf)-wz*math.sin(phi_cf)
            phi_cf=alpha*(phi_cf+phidot*T)+(1-alpha)*ra
            th_cf=alpha*(th_cf+thdot*T)+(1-alpha)*pa
        est['euler_cf']+=(wy*math.sin(phi_cf)+wz*math.cos(phi_cf))/math.cos(th_cf)*T
        tru+=wrap(r['true']-prev_true); prev_true=r['true']
        for k in est: errs[k].append((r['t'],math.degrees(est[k]-tru)))
    out=[]
    for k in est:
        e=errs[k]
        pick=lambda t: [v for tt,v in e if tt>=t][0] if [v for tt,v in e if tt>=t] else float('nan')
        out.append('%s: %s max %.1f'%(k,[round(pick(t),1) for t in (10,30,60,119)], max(abs(v) for _,v in e)))
    world_err=math.degrees(R[-1]['world']-tru)
    print(f, 'world-int err at end %.1f'%world_err); print('  '+'\n  '.join(out))
for f in sys.argv[1:]: run(f)
