/* hand_rnea.c -- hand-written recursive Newton-Euler inverse dynamics of the planar n-link
 * chain (the reference for benchmarks/bench_c.py; see hand.h).  Compile with -DNQ=n.
 *
 *   tau = H(q) v + M(q, qd) qd + G(q)
 *
 * Link frames: x along link i, rotated by the relative angle q_i from frame i-1.  Gravity
 * (g along -y) enters as an upward base acceleration (0, g).  Per link: one sin/cos pair
 * (one sincos call), two 2-D rotations and about 30 flops.
 *
 * Forward pass (i = 1 ... n): angular rate w_i and acceleration al_i, the acceleration
 * (ax, ay) of joint i in frame i, the inertial force m_i * (centre-of-mass acceleration).
 * Backward pass (i = n ... 1): force f_i and moment n_i that link i-1 exerts on link i at
 * joint i; tau_i = n_i. */
#include <math.h>

#include "hand.h"

#ifndef NQ
#error "compile with -DNQ=<number of links>"
#endif

void hand_rnea(const double *q, const double *qd, const double *v, const double *p, double *tau)
{
    const double *l = p, *m = p + NQ, *lc = p + 2 * NQ, *I = p + 3 * NQ;
    const double g = p[4 * NQ];
    double c[NQ], s[NQ], al[NQ], fcx[NQ], fcy[NQ];
    double ax = 0.0, ay = g;          /* joint acceleration, base frame: gravity trick */
    double wi = 0.0, ali = 0.0;
    double fx = 0.0, fy = 0.0, n = 0.0;
    int i;

    for (i = 0; i < NQ; ++i) {
        const double ci = cos(q[i]), si = sin(q[i]);
        const double bx = ci * ax + si * ay;       /* joint i acceleration in frame i */
        const double by = ci * ay - si * ax;
        double w2;
        wi += qd[i];
        ali += v[i];
        w2 = wi * wi;
        fcx[i] = m[i] * (bx - w2 * lc[i]);         /* m_i * centre-of-mass acceleration */
        fcy[i] = m[i] * (by + ali * lc[i]);
        ax = bx - w2 * l[i];                        /* joint i+1 acceleration in frame i */
        ay = by + ali * l[i];
        c[i] = ci;
        s[i] = si;
        al[i] = ali;
    }
    for (i = NQ - 1; i >= 0; --i) {
        /* (fx, fy), n: what link i exerts on link i+1 (frame i+1); rotate into frame i */
        double gx = 0.0, gy = 0.0;
        if (i + 1 < NQ) {
            gx = c[i + 1] * fx - s[i + 1] * fy;
            gy = s[i + 1] * fx + c[i + 1] * fy;
        }
        n = n + I[i] * al[i] + lc[i] * fcy[i] + l[i] * gy;
        fx = fcx[i] + gx;
        fy = fcy[i] + gy;
        tau[i] = n;
    }
}
