/* hand_ctrl2.c -- hand-written closed-form controller step for the planar 2-link arm,
 * switching reading 'lyapunov' (the reference for benchmarks/bench_c.py; see hand.h).
 *
 * The textbook 2-link model in relative angles (hand2_closed.h, the closed form hand_ctrl.c
 * uses at n = 2), parameters read from p and its constants folded at every call (like the
 * generated kernel, which takes them as a runtime input).  double only: the bench's precision. */
#include <math.h>

#include "hand.h"
#include SMC_H   /* the library measured against: which protections it compiled in */
#include "hand2_closed.h"   /* the closed form, shared with hand_ctrl.c */

#define HAND2_Z_MAX SMC2_HAS_Z_MAX
#define HAND2_FREEZE SMC2_HAS_FREEZE

static double clamp(double x, double lim)
{
    return x > lim ? lim : (x < -lim ? -lim : x);
}

static double sgn(double x)
{
    return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0);
}

void hand_ctrl2_step(const double q[2], const double qd[2], const double qdd[2],
                     const double ref[6], const double z[2], double dt, const double p[9],
                     const double kp[2], const double kv[2], const double w[2],
                     const double tau_max[2], const double z_max[2], double freeze,
                     double tau[2], double z_next[2], double s[2], double tau_sw[2])
{
    double k[5];
    hand2_fold(p, p + 2, p + 4, p + 6, p[8], k);   /* p = [l, m, lc, I, g], as hand_setup folds them */

    const double e1 = q[0] - ref[0], e2 = q[1] - ref[1];
    const double ed1 = qd[0] - ref[2], ed2 = qd[1] - ref[3];
    const double pd1 = kv[0] * ed1 + kp[0] * e1, pd2 = kv[1] * ed2 + kp[1] * e2;
    const double a[2] = {ref[4] - pd1 - z[0], ref[5] - pd2 - z[1]};
    const double s_1 = (qdd[0] - ref[4]) + pd1, s_2 = (qdd[1] - ref[5]) + pd2;
    double tu[2];
    double t1, t2;

    hand2_closed_form(k, q, qd, a, z, tu, tau_sw);   /* tau_sw = -H0(q) z */
    t1 = tu[0];
    t2 = tu[1];
    tau[0] = clamp(t1, tau_max[0]);
    tau[1] = clamp(t2, tau_max[1]);
    s[0] = s_1;
    s[1] = s_2;
    {
        double zd1 = sgn(s_1) * w[0], zd2 = sgn(s_2) * w[1];
#if HAND2_FREEZE
        if (freeze > 0.0 && (fabs(t1) > tau_max[0] || fabs(t2) > tau_max[1])) {
            zd1 = zd2 = 0.0;
        }
#else
        (void)freeze;
#endif
#if HAND2_Z_MAX
        /* the clip alone: at the bound and pushing outwards, z + dt zd lies beyond it and clips
         * to it, as z itself does (the library's reasoning, controller.anti_windup) */
        z_next[0] = clamp(z[0] + dt * zd1, z_max[0]);
        z_next[1] = clamp(z[1] + dt * zd2, z_max[1]);
#else
        (void)z_max;
        z_next[0] = z[0] + dt * zd1;
        z_next[1] = z[1] + dt * zd2;
#endif
    }
}

/* The same step as a careful engineer would ship it: every input checked finite (dt > 0), the
 * outputs checked finite, 0 on success, 1 on an error (outputs then unspecified). */
static int all_finite(const double *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(x[i])) return 0;
    }
    return 1;
}

int hand_ctrl2_step_checked(const double q[2], const double qd[2], const double qdd[2],
                            const double ref[6], const double z[2], double dt, const double p[9],
                            const double kp[2], const double kv[2], const double w[2],
                            const double tau_max[2], const double z_max[2], double freeze,
                            double tau[2], double z_next[2], double s[2], double tau_sw[2])
{
    if (!(all_finite(q, 2) && all_finite(qd, 2) && all_finite(qdd, 2) && all_finite(ref, 6) &&
          all_finite(z, 2) && isfinite(dt) && dt > 0.0)) {
        return 1;
    }
    hand_ctrl2_step(q, qd, qdd, ref, z, dt, p, kp, kv, w, tau_max, z_max, freeze, tau, z_next, s, tau_sw);
    return (all_finite(tau, 2) && all_finite(z_next, 2) && all_finite(s, 2) && all_finite(tau_sw, 2)) ? 0 : 1;
}
