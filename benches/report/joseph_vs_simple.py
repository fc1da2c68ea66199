"""Joseph's covariance update against the simple one, `(I - K H) P` made symmetric, and the
short form trajx-track uses (`(I - K H) P` with `I - K1` taken as `R S^-1`), for a
position measurement (H = [I 0]) in f64, each against a 60-digit `decimal` reference of the
same update: the RTS row's sequence of benches/REPORT.md (300 steps at 30 Hz) and single
updates of random ill-conditioned priors by measurements 1e2 to 1e14 times more precise than
the prior position. The evidence for trajx-track's choice of the short form over the simple
one (kalman.rs `update_position_sym`, the REPORT.md Limits, RTS row); standard library only:

    python3 benches/report/joseph_vs_simple.py
"""
import random, math
from decimal import Decimal as D, getcontext
getcontext().prec = 60

def mat(n, m, f): return [[f(i, j) for j in range(m)] for i in range(n)]
def mul(a, b): return [[sum((a[i][k] * b[k][j] for k in range(len(b))), a[i][0]*0) for j in range(len(b[0]))] for i in range(len(a))]
def tr(a): return [list(r) for r in zip(*a)]
def add(a, b): return [[x + y for x, y in zip(r, s)] for r, s in zip(a, b)]
def sub(a, b): return [[x - y for x, y in zip(r, s)] for r, s in zip(a, b)]
def inv2(s):
    det = s[0][0]*s[1][1] - s[0][1]*s[1][0]
    return [[s[1][1]/det, -s[0][1]/det], [-s[1][0]/det, s[0][0]/det]]
def eye(n, one): return mat(n, n, lambda i, j: one if i == j else one*0)

def update(p, r, form, one):
    h = [[one, 0*one, 0*one, 0*one], [0*one, one, 0*one, 0*one]]
    s = add(mul(mul(h, p), tr(h)), r)
    k = mul(mul(p, tr(h)), inv2(s))
    ikh = sub(eye(4, one), mul(k, h))
    if form == "joseph":
        out = add(mul(mul(ikh, p), tr(ikh)), mul(mul(k, r), tr(k)))
    elif form == "short":
        # trajx-track's form: (I - K H) P with its position rows' I - K1 taken as R S^-1
        # (equal in exact arithmetic, S = A + R), so nothing is subtracted from I: the
        # position block R S^-1 A, the cross block R S^-1 B, the velocity block D - K2 B; as
        # kalman.rs computes it, every product with adj(S) and divided by det at its end
        det = s[0][0]*s[1][1] - s[0][1]*s[1][0]
        adj = [[s[1][1], -s[0][1]], [-s[1][0], s[0][0]]]
        e = mul(r, adj)
        a = [row[:2] for row in p[:2]]
        b = [row[2:] for row in p[:2]]
        d = [row[2:] for row in p[2:]]
        k2a = mul([row[:2] for row in p[2:]], adj)
        div = lambda m: [[x / det for x in row] for row in m]
        ea, eb, dv = div(mul(e, a)), div(mul(e, b)), sub(d, div(mul(k2a, b)))
        out = [ea[0] + eb[0], ea[1] + eb[1], tr(eb)[0] + dv[0], tr(eb)[1] + dv[1]]
    else:
        out = mul(ikh, p)
    return [[(out[i][j] + out[j][i]) / 2 for j in range(4)] for i in range(4)]  # symmetric

def predict(p, dt, q, one):
    f = eye(4, one); f[0][2] = f[1][3] = dt
    a, b, c = q*dt*dt*dt/3, q*dt*dt/2, q*dt
    qm = [[a, 0*one, b, 0*one], [0*one, a, 0*one, b], [b, 0*one, c, 0*one], [0*one, b, 0*one, c]]
    return add(mul(mul(f, p), tr(f)), qm)

def chol_ok(p):
    # positive definite by Cholesky in float
    n = 4; l = [[0.0]*n for _ in range(n)]
    for j in range(n):
        d = p[j][j] - sum(l[j][k]**2 for k in range(j))
        if not d > 0: return False
        l[j][j] = math.sqrt(d)
        for i in range(j+1, n):
            l[i][j] = (p[i][j] - sum(l[i][k]*l[j][k] for k in range(j))) / l[j][j]
    return True

def relerr(a, ref):
    scale = max(abs(float(ref[i][i])) for i in range(4))
    return max(abs(a[i][j] - float(ref[i][j])) for i in range(4) for j in range(4)) / scale

def relerr_pos(a, ref):
    scale = max(abs(float(ref[i][i])) for i in range(2))
    return max(abs(a[i][j] - float(ref[i][j])) for i in range(2) for j in range(2)) / scale

def relerr_vel(a, ref):
    scale = max(abs(float(ref[i][i])) for i in range(2, 4))
    return max(abs(a[i][j] - float(ref[i][j])) for i in range(2, 4) for j in range(2, 4)) / scale

def todec(m): return [[D(repr(x)) for x in r] for r in m]

# (a) the RTS bench's sequence: 300 updates at 30 Hz, R = diag(0.25, 0.04), q = 2, prior
# diag(0.25, 0.04, 400, 400); each form run in f64 and its error after every step against
# the decimal run of the same form's exact value (the two forms are equal in exact arithmetic)
p0 = [[0.25, 0, 0, 0], [0, 0.04, 0, 0], [0, 0, 400.0, 0], [0, 0, 0, 400.0]]
r = [[0.25, 0.0], [0.0, 0.04]]
for form in ("joseph", "short", "simple"):
    pf, pd = [list(map(float, x)) for x in p0], todec(p0)
    worst = 0.0
    for k in range(300):
        pf = update(predict(pf, 1/30, 2.0, 1.0), r, form, 1.0)
        pd = update(predict(pd, D(1)/D(30), D(2), D(1)), todec(r), "joseph", D(1))
        worst = max(worst, relerr(pf, pd))
    print(f"bench sequence, {form:6s}: worst relative error over 300 steps {worst:.2e}")

# (b) single updates of random ill-conditioned priors by precise measurements: the ratio of
# the prior's position variance to R's from 1e2 to 1e14
random.seed(1)
for ratio_exp in (2, 6, 10, 12, 14):
    stats = {"joseph": [0, 0.0, 0.0, 0.0], "short": [0, 0.0, 0.0, 0.0], "simple": [0, 0.0, 0.0, 0.0]}
    for trial in range(200):
        a = [[random.uniform(-1, 1) for _ in range(4)] for _ in range(4)]
        sc = [10 ** random.uniform(-1, 1) for _ in range(4)]
        p = [[sum(a[i][k]*a[j][k] for k in range(4)) * sc[i]*sc[j] + (0.01*sc[i]**2 if i == j else 0) for j in range(4)] for i in range(4)]
        rv = max(p[0][0], p[1][1]) * 10 ** (-ratio_exp)
        c = 0.3 * rv * random.uniform(-1, 1)
        rr = [[rv, c], [c, rv * random.uniform(0.5, 2)]]
        ref = update(todec(p), todec(rr), "joseph", D(1))
        for form in ("joseph", "short", "simple"):
            out = update(p, rr, form, 1.0)
            if not chol_ok(out): stats[form][0] += 1
            stats[form][1] = max(stats[form][1], relerr(out, ref))
            stats[form][2] = max(stats[form][2], relerr_pos(out, ref))
            stats[form][3] = max(stats[form][3], relerr_vel(out, ref))
    print(f"P/R ~ 1e{ratio_exp:<2d}: " + "; ".join(
        f"{f} not PD {n}/200, worst error {e:.1e} of the largest variance, {ep:.1e} of the position block's, {ev:.1e} of the velocity block's"
        for f, (n, e, ep, ev) in stats.items()))
