# Replays heading_probe.rs rows (CSV files as arguments) with a quaternion carried on the
# three gyro sums, corrected towards the accelerometer gravity by 0 and 0.05 per update,
# with the measured bias (b) and the true one (tb); prints the heading error at 10, 30, 60,
# 119 s and its largest. docs/experiments.md, 2026-12-22.
import csv, math, sys
D=math.pi/180
def wrap(a): return (a+math.pi)%(2*math.pi)-math.pi
def qmul(a,b):
    ax,ay,az,aw=a; bx,by,bz,bw=b
    return (aw*bx+ax*bw+ay*bz-az*by, aw*by-ax*bz+ay*bw+az*bx, aw*bz+ax*by-ay*bx+az*bw, aw*bw-ax*bx-ay*by-az*bz)
def norm(q):
    n=math.sqrt(sum(c*c for c in q)); return tuple(c/n for c in q)
def yaw(q):
    x,y,z,w=q; return math.atan2(2*(x*y+w*z),1-2*(y*y+z*z))
def exp_rot(w,T):
    a=math.sqrt(sum(c*c for c in w))*T
    if a<1e-12: return (0,0,0,1)
    u=[c*T/a for c in w]; s=math.sin(a/2)
    return (u[0]*s,u[1]*s,u[2]*s,math.cos(a/2))
def tiltq(roll,pitch,yw=0):
    cr,sr=math.cos(roll/2),math.sin(roll/2); cp,sp=math.cos(pitch/2),math.sin(pitch/2); cy,sy=math.cos(yw/2),math.sin(yw/2)
    return (sr*cp*cy-cr*sp*sy, cr*sp*cy+sr*cp*sy, cr*cp*sy-sr*sp*cy, cr*cp*cy+sr*sp*sy)
B='b'
def run(f, corr):
    R=[{k:float(v) for k,v in r.items()} for r in csv.DictReader(open(f))][1:]
    T=0.1
    r0=R[0]
    q0=(r0['qx'],r0['qy'],r0['qz'],r0['qw'])
    ax,ay,az=r0['ax'],r0['ay'],r0['az']
    q=tiltq(math.atan2(ay,az), math.atan2(-ax,math.hypot(ay,az)), 0)
    yaw0=yaw(q); tru0=r0['true']
    errs=[]
    for r in R[1:]:
        n=max(r['n'],1)
        w=[(r['s'+a]/n-r[B+a])/131*D for a in 'xyz']
        q=norm(qmul(q,exp_rot(w,T)))  # body-frame rates: q <- q * dq
        if corr>0:
            # accelerometer tilt correction: rotate q a fraction toward gravity
            ax,ay,az=r['ax'],r['ay'],r['az']; gn=math.sqrt(ax*ax+ay*ay+az*az)
            # predicted up in body: R^T z
            x,y,z,ww=q
            up=(2*(x*z-ww*y), 2*(y*z+ww*x), 1-2*(x*x+y*y))
            meas=(ax/gn,ay/gn,az/gn)
            c=(up[1]*meas[2]-up[2]*meas[1], up[2]*meas[0]-up[0]*meas[2], up[0]*meas[1]-up[1]*meas[0])
            # small rotation (body frame) that takes up toward meas, inverse sense
            q=norm(qmul(q,exp_rot([-corr*ci for ci in c],1.0)))
        errs.append((r['t'], math.degrees(wrap((yaw(q)-yaw0)-(r['true']-tru0)))))
    pick=lambda t: [v for tt,v in errs if tt>=t][0]
    print(f, 'corr',corr, [round(pick(t),1) for t in (10,30,60,119)], 'max %.1f'%max(abs(v) for _,v in errs))
for f in sys.argv[1:]:
    for b in ('b','tb'):
        B=b; print(b)
        for c in (0,0.05): run(f,c)
