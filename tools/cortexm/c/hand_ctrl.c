/* hand_ctrl.c -- the hand-written controller of hand_ctrl.h (a reference for the benchmarks
 * and the Cortex-M4F report; not part of the generated library).
 *
 * Closed form (n = 2), relative angles, link constants folded by hand_setup:
 *   J1 = I1 + m1 lc1^2 + m2 l1^2,  J2 = I2 + m2 lc2^2,  b1 = m1 lc1 + m2 l1,  b2 = m2 lc2
 *   H11 = J1 + J2 + 2 l1 b2 cos q2,  H12 = J2 + l1 b2 cos q2,  H22 = J2
 *   C(q, qd) qd = l1 b2 sin q2 [-(2 qd1 + qd2) qd2, qd1^2]
 *   G = g [b1 cos q1 + b2 cos(q1 + q2), b2 cos(q1 + q2)]
 * sin/cos of q1 and q1 + q2; cos q2 and sin q2 by the addition theorem (hand2_closed.h, which
 * hand_ctrl2.c shares).
 *
 * Recursive Newton-Euler (any n), world frame, absolute angles th_i = q_1 + ... + q_i,
 * u_i = (cos th_i, sin th_i).  Forward: rate w_i, acceleration al_i, joint acceleration A_i
 * (A_1 = (0, g): gravity as an upward base acceleration), d_i = al_i u_i^perp - w_i^2 u_i,
 *   F_i = m_i A_i + m_i lc_i d_i          (m_i times the centre-of-mass acceleration)
 *   P_i = J_i al_i + m_i lc_i (u_i x A_i)  (J_i = I_i + m_i lc_i^2: moment of F_i, I_i al_i)
 *   A_{i+1} = A_i + l_i d_i.
 * Backward: f = force of link i on link i+1, tau_i = tau_{i+1} + P_i + l_i (u_i x f), f += F_i.
 * H0 z is the same recursion with rates, gravity and the velocity terms dropped (second
 * channel, sharing the sin/cos). */
#include "hand_ctrl.h"
#if HAND_CLOSED_FORM
#include "hand2_closed.h"   /* the closed form, shared with hand_ctrl2.c */
#endif

/* The recursions' loops unrolled (n is a compile-time constant) where the build optimises for
 * speed, as one would for a benchmark's reference: GCC 8+ only (clang defines __GNUC__ 4),
 * not under -Os, where flash matters more. */
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ >= 8 && !defined(__OPTIMIZE_SIZE__)
#define HAND_UNROLL _Pragma("GCC unroll 32")
#else
#define HAND_UNROLL
#endif

/* 1 when the n values are finite (x * 0 is 0 exactly for finite x; one branch-free pass) */
static int finite_n(const smc_real *x, int n)
{
    smc_real t = SMC_LIT(0.0);
    int i;
    for (i = 0; i < n; ++i) {
        t += x[i] * SMC_LIT(0.0);
    }
    return t == SMC_LIT(0.0);
}

int hand_setup(hand_ctrl *c, const SMC_FN(params) *p)
{
    hand_ctrl h;
    int i;
    if (!c || !p) return HAND_E_PARAM;
    if (p->law != SMC_LAW_DSMC || p->switching != SMC_SWITCHING_LYAPUNOV || p->model.gx != SMC_LIT(0.0)) {
        return HAND_E_UNSUPPORTED;
    }
#if HAND_FREEZE
    if (p->freeze_on_saturation != 0 && p->freeze_on_saturation != 1) {
        return HAND_E_PARAM;
    }
#else
    if (p->freeze_on_saturation != 0) {
        return HAND_E_UNSUPPORTED;
    }
#endif
    if (!(finite_n(p->model.l, HAND_NQ) && finite_n(p->model.m, HAND_NQ) && finite_n(p->model.lc, HAND_NQ) &&
          finite_n(p->model.I, HAND_NQ) && finite_n(&p->model.g, 1) && finite_n(p->kp, HAND_NQ) &&
          finite_n(p->kv, HAND_NQ) && finite_n(p->w, HAND_NQ) && finite_n(p->tau_max, HAND_NQ) &&
          finite_n(p->z_max, HAND_NQ))) {
        return HAND_E_PARAM;
    }
    for (i = 0; i < HAND_NQ; ++i) {
        if (p->model.lcy[i] != SMC_LIT(0.0) || p->model.offset[i] != SMC_LIT(0.0) ||
            p->model.sense[i] != SMC_LIT(1.0)) {
            return HAND_E_UNSUPPORTED;
        }
        if (!(p->model.l[i] > SMC_LIT(0.0) && p->model.m[i] > SMC_LIT(0.0) && p->model.I[i] >= SMC_LIT(0.0) &&
              p->w[i] >= SMC_LIT(0.0) && p->tau_max[i] >= SMC_LIT(0.0) && p->z_max[i] >= SMC_LIT(0.0))) {
            return HAND_E_PARAM;
        }
        h.kp[i] = p->kp[i];
        h.kv[i] = p->kv[i];
        h.w[i] = p->w[i];
        h.tau_max[i] = p->tau_max[i] > SMC_LIT(0.0) ? p->tau_max[i] : SMC_INF;
#if HAND_Z_MAX
        h.z_max[i] = p->z_max[i] > SMC_LIT(0.0) ? p->z_max[i] : SMC_INF;
#else
        if (p->z_max[i] != SMC_LIT(0.0)) {
            return HAND_E_UNSUPPORTED;
        }
#endif
        h.z[i] = h.s[i] = h.tau_sw[i] = h.tau[i] = SMC_LIT(0.0);
#if !HAND_CLOSED_FORM
        h.l[i] = p->model.l[i];
        h.m[i] = p->model.m[i];
        h.mlc[i] = p->model.m[i] * p->model.lc[i];
        h.J[i] = p->model.I[i] + h.mlc[i] * p->model.lc[i];
#endif
    }
#if HAND_CLOSED_FORM
    hand2_fold(p->model.l, p->model.m, p->model.lc, p->model.I, p->model.g, h.k);
#else
    h.g = p->model.g;
#endif
#if HAND_FREEZE
    h.freeze = p->freeze_on_saturation;
#endif
    h.ready = 1;
    *c = h;
    return HAND_OK;
}

int hand_step(hand_ctrl *c, const SMC_FN(input) *in, smc_real dt, smc_real tau_out[HAND_NQ])
{
    smc_real a[HAND_NQ], s[HAND_NQ], t[HAND_NQ], sw[HAND_NQ], zn[HAND_NQ], chk = SMC_LIT(0.0);
    int i, hold;
    if (!c || !in || !tau_out) {
        if (tau_out) {
            for (i = 0; i < HAND_NQ; ++i) tau_out[i] = SMC_LIT(0.0);
        }
        return HAND_E_PARAM;
    }
    if (!c->ready || !finite_n(c->z, HAND_NQ)) {
        for (i = 0; i < HAND_NQ; ++i) tau_out[i] = SMC_LIT(0.0);
        return HAND_E_STATE;
    }
    for (i = 0; i < HAND_NQ; ++i) {
        chk += in->q[i] * SMC_LIT(0.0) + in->qd[i] * SMC_LIT(0.0) + in->qdd[i] * SMC_LIT(0.0) +
               in->q_ref[i] * SMC_LIT(0.0) + in->qd_ref[i] * SMC_LIT(0.0) + in->qdd_ref[i] * SMC_LIT(0.0);
    }
    if (!(chk == SMC_LIT(0.0) && dt * SMC_LIT(0.0) == SMC_LIT(0.0) && dt > SMC_LIT(0.0))) {
        for (i = 0; i < HAND_NQ; ++i) tau_out[i] = SMC_LIT(0.0);
        return HAND_E_INPUT;
    }
    for (i = 0; i < HAND_NQ; ++i) {
        const smc_real pd = c->kv[i] * (in->qd[i] - in->qd_ref[i]) + c->kp[i] * (in->q[i] - in->q_ref[i]);
        a[i] = in->qdd_ref[i] - pd - c->z[i];
        s[i] = (in->qdd[i] - in->qdd_ref[i]) + pd;
    }
#if HAND_CLOSED_FORM
    hand2_closed_form(c->k, in->q, in->qd, a, c->z, t, sw);
#else
    {
        smc_real cs[HAND_NQ], sn[HAND_NQ], Fx[HAND_NQ], Fy[HAND_NQ], P[HAND_NQ];
        smc_real Bx[HAND_NQ], By[HAND_NQ], Q[HAND_NQ];
        smc_real ax = SMC_LIT(0.0), ay = c->g, bx = SMC_LIT(0.0), by = SMC_LIT(0.0);
        smc_real th = SMC_LIT(0.0), w = SMC_LIT(0.0), al = SMC_LIT(0.0), be = SMC_LIT(0.0);
        smc_real fx = SMC_LIT(0.0), fy = SMC_LIT(0.0), gx = SMC_LIT(0.0), gy = SMC_LIT(0.0);
        smc_real n = SMC_LIT(0.0), nz = SMC_LIT(0.0);
        HAND_UNROLL
        for (i = 0; i < HAND_NQ; ++i) {
            smc_real ci, si, w2, dx, dy, ex, ey;
            th += in->q[i];
            ci = SMC_COS(th);
            si = SMC_SIN(th);
            w += in->qd[i];
            al += a[i];
            be += c->z[i];
            w2 = w * w;
            dx = -al * si - w2 * ci;
            dy = al * ci - w2 * si;
            ex = -be * si;
            ey = be * ci;
            Fx[i] = c->m[i] * ax + c->mlc[i] * dx;
            Fy[i] = c->m[i] * ay + c->mlc[i] * dy;
            P[i] = c->J[i] * al + c->mlc[i] * (ci * ay - si * ax);
            Bx[i] = c->m[i] * bx + c->mlc[i] * ex;
            By[i] = c->m[i] * by + c->mlc[i] * ey;
            Q[i] = c->J[i] * be + c->mlc[i] * (ci * by - si * bx);
            ax += c->l[i] * dx;
            ay += c->l[i] * dy;
            bx += c->l[i] * ex;
            by += c->l[i] * ey;
            cs[i] = ci;
            sn[i] = si;
        }
        HAND_UNROLL
        for (i = HAND_NQ - 1; i >= 0; --i) {
            n += P[i] + c->l[i] * (cs[i] * fy - sn[i] * fx);
            nz += Q[i] + c->l[i] * (cs[i] * gy - sn[i] * gx);
            fx += Fx[i];
            fy += Fy[i];
            gx += Bx[i];
            gy += By[i];
            t[i] = n;
            sw[i] = -nz;
        }
    }
#endif
    /* z' = sgn(s) W, with the library's anti-windup: all 0 while a joint saturates when freeze
     * is on; then z clipped to [-z_max, z_max] (which also stops a joint at its bound pushing
     * outwards: z + dt z' lies beyond the bound and clips to it, as z itself does) */
    hold = 0;
#if HAND_FREEZE
    if (c->freeze) {
        for (i = 0; i < HAND_NQ; ++i) {
            hold |= (t[i] > c->tau_max[i]) | (t[i] < -c->tau_max[i]);
        }
    }
#endif
    chk = SMC_LIT(0.0);
    for (i = 0; i < HAND_NQ; ++i) {
        const smc_real sg = s[i] > SMC_LIT(0.0) ? SMC_LIT(1.0) : (s[i] < SMC_LIT(0.0) ? SMC_LIT(-1.0) : SMC_LIT(0.0));
        const smc_real zd = sg * c->w[i], zi = c->z[i];
        const smc_real zv = zi + dt * (hold ? SMC_LIT(0.0) : zd);   /* z + dt 0 when held, as the library */
#if HAND_Z_MAX
        const smc_real lim = c->z_max[i];
        zn[i] = zv > lim ? lim : (zv < -lim ? -lim : zv);
#else
        zn[i] = zv;
#endif
        chk += t[i] * SMC_LIT(0.0) + sw[i] * SMC_LIT(0.0) + s[i] * SMC_LIT(0.0) + zn[i] * SMC_LIT(0.0);
    }
    if (chk != SMC_LIT(0.0)) {   /* before the clamp, which would turn a NaN into the limit */
        for (i = 0; i < HAND_NQ; ++i) tau_out[i] = SMC_LIT(0.0);
        return HAND_E_NONFINITE;
    }
    for (i = 0; i < HAND_NQ; ++i) {
        const smc_real lim = c->tau_max[i];
        const smc_real ti = t[i] > lim ? lim : (t[i] < -lim ? -lim : t[i]);
        c->z[i] = zn[i];
        c->s[i] = s[i];
        c->tau_sw[i] = sw[i];
        c->tau[i] = ti;
        tau_out[i] = ti;
    }
    return HAND_OK;
}
