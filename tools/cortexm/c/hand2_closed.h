/* hand2_closed.h -- the two-link closed form of the hand-written references, written once:
 * hand_ctrl.c (n = 2, constants folded by hand_setup) and hand_ctrl2.c (the kernels' argument
 * layout, constants folded at every call) both compute their torques with it.
 *
 * Textbook 2-link model in relative angles (link i: length l_i, mass m_i, centre of mass lc_i
 * along it, inertia I_i about it; gravity g along -y):
 *   J1 = I1 + m1 lc1^2 + m2 l1^2,  J2 = I2 + m2 lc2^2,  b1 = m1 lc1 + m2 l1,  b2 = m2 lc2
 *   H11 = J1 + J2 + 2 l1 b2 cos q2,  H12 = J2 + l1 b2 cos q2,  H22 = J2
 *   C(q, qd) qd = l1 b2 sin q2 [-(2 qd1 + qd2) qd2, qd1^2]
 *   G = g [b1 cos q1 + b2 cos(q1 + q2), b2 cos(q1 + q2)]
 * from the constants k = [J1 + J2, J2, l1 b2, g b1, g b2] (hand2_fold):
 *   t  = H0(q) a + C(q, qd) qd + G0(q)   (the unsaturated torque for the acceleration a)
 *   sw = -H0(q) z
 * sin/cos of q1 and q1 + q2 (a compiler pairs each into one sincos); cos q2 and sin q2 by the
 * addition theorem.  Include it after the generated header (smc_real, SMC_SIN, SMC_COS,
 * SMC_LIT); static, so that each reference compiles (and inlines) its own copy.
 */
#ifndef HAND2_CLOSED_H
#define HAND2_CLOSED_H

/* the link constants k of links (l, m, lc, I)[0..1] and gravity g */
static void hand2_fold(const smc_real l[2], const smc_real m[2], const smc_real lc[2], const smc_real I[2],
                       smc_real g, smc_real k[5])
{
    const smc_real J1 = I[0] + m[0] * lc[0] * lc[0] + m[1] * l[0] * l[0];
    const smc_real J2 = I[1] + m[1] * lc[1] * lc[1];
    const smc_real b1 = m[0] * lc[0] + m[1] * l[0], b2 = m[1] * lc[1];
    k[0] = J1 + J2;
    k[1] = J2;
    k[2] = l[0] * b2;
    k[3] = g * b1;
    k[4] = g * b2;
}

static void hand2_closed_form(const smc_real k[5], const smc_real q[2], const smc_real qd[2],
                              const smc_real a[2], const smc_real z[2], smc_real t[2], smc_real sw[2])
{
    const smc_real q12 = q[0] + q[1];
    const smc_real c1 = SMC_COS(q[0]), s1 = SMC_SIN(q[0]);
    const smc_real c12 = SMC_COS(q12), s12 = SMC_SIN(q12);
    const smc_real hc = k[2] * (c12 * c1 + s12 * s1);   /* l1 b2 cos(q12 - q1) */
    const smc_real hs = k[2] * (s12 * c1 - c12 * s1);   /* l1 b2 sin(q12 - q1) */
    const smc_real H11 = k[0] + SMC_LIT(2.0) * hc, H12 = k[1] + hc, H22 = k[1];
    const smc_real g2 = k[4] * c12;
    t[0] = H11 * a[0] + H12 * a[1] - hs * (SMC_LIT(2.0) * qd[0] + qd[1]) * qd[1] + k[3] * c1 + g2;
    t[1] = H12 * a[0] + H22 * a[1] + hs * qd[0] * qd[0] + g2;
    sw[0] = -(H11 * z[0] + H12 * z[1]);
    sw[1] = -(H12 * z[0] + H22 * z[1]);
}

#endif /* HAND2_CLOSED_H */
