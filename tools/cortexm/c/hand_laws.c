/* hand_laws.c -- see hand_laws.h. */
#include "hand_laws.h"

#include <math.h>

#if SMC_N != 2
#error "hand_laws.c is the two-link closed form"
#endif

static int fin(const smc_real *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(x[i])) return 0;
    }
    return 1;
}

static smc_real sgn(smc_real x)
{
    return x > SMC_LIT(0.0) ? SMC_LIT(1.0) : (x < SMC_LIT(0.0) ? SMC_LIT(-1.0) : SMC_LIT(0.0));
}

/* what both steps check first: set up with a finite state x (nx entries), dt, the inputs they read */
#if defined(__GNUC__)
__attribute__((always_inline))
#endif
static inline int step_check(int ready, const smc_real *x, int nx, const SMC_FN(input) *in, smc_real dt)
{
    if (ready != 1 || !fin(x, nx)) return HL_E_STATE;
    if (!(isfinite(dt) && dt > SMC_LIT(0.0))) return HL_E_INPUT;
    if (!(fin(in->q, 2) && fin(in->qd, 2) && fin(in->q_ref, 2) && fin(in->qd_ref, 2) && fin(in->qdd_ref, 2))) {
        return HL_E_INPUT;
    }
    return HL_OK;
}

/* the paper's links only: no friction, armature, lateral centre of mass, offsets, senses */
static int paper_chain(const SMC_FN(chain) *m)
{
    int i;
    if (m->gx != SMC_LIT(0.0)) return 0;
    for (i = 0; i < 2; ++i) {
        if (m->lcy[i] != SMC_LIT(0.0) || m->offset[i] != SMC_LIT(0.0) || m->sense[i] != SMC_LIT(1.0) ||
            m->fv[i] != SMC_LIT(0.0) || m->fc[i] != SMC_LIT(0.0) || m->armature[i] != SMC_LIT(0.0)) {
            return 0;
        }
    }
    return 1;
}

int hl_sta_setup(hl_sta *h, const SMC_FN(params) *p)
{
    const SMC_FN(chain) *m = &p->model;
    smc_real b1, b2, J1, J2;
    int i;
    if (p->law != SMC_LAW_STA || !paper_chain(m)) return HL_E_UNSUPPORTED;
    for (i = 0; i < 2; ++i) {
        if (!(isfinite(p->c[i]) && p->kv[i] > SMC_LIT(0.0) && p->w[i] >= SMC_LIT(0.0) && p->kp[i] >= SMC_LIT(0.0) &&
              isfinite(p->kv[i]) && isfinite(p->w[i]) && isfinite(p->kp[i]))) {
            return HL_E_PARAM;
        }
        h->c[i] = p->c[i];
        h->k1[i] = p->kv[i];
        h->k2[i] = p->w[i];
        h->k3[i] = p->kp[i];
        h->z[i] = SMC_LIT(0.0);
    }
    b1 = m->m[0] * m->lc[0] + m->m[1] * m->l[0];
    b2 = m->m[1] * m->lc[1];
    J1 = m->I[0] + m->m[0] * m->lc[0] * m->lc[0] + m->m[1] * m->l[0] * m->l[0];
    J2 = m->I[1] + m->m[1] * m->lc[1] * m->lc[1];
    h->k[0] = J1 + J2;
    h->k[1] = J2;
    h->k[2] = m->l[0] * b2;
    h->k[3] = m->g * b1;
    h->k[4] = m->g * b2;
    h->ready = 1;
    return HL_OK;
}

int hl_sta_step(hl_sta *h, const SMC_FN(input) *in, smc_real dt, smc_real tau_out[2])
{
    smc_real s[2], a[2], t[2];
    int i, st = step_check(h->ready, h->z, 2, in, dt);
    if (st != HL_OK) return st;
    for (i = 0; i < 2; ++i) {
        const smc_real e = in->q[i] - in->q_ref[i], ed = in->qd[i] - in->qd_ref[i];
        s[i] = ed + h->c[i] * e;
        a[i] = in->qdd_ref[i] - h->c[i] * ed -
               (h->k1[i] * sgn(s[i]) * SMC_SQRT(SMC_FABS(s[i])) + h->k3[i] * s[i] + h->z[i]);
    }
    {
        const smc_real *k = h->k, *qd = in->qd;
        const smc_real c1 = SMC_COS(in->q[0]), c2 = SMC_COS(in->q[1]), s2 = SMC_SIN(in->q[1]);
        const smc_real c12 = SMC_COS(in->q[0] + in->q[1]);
        const smc_real hc = k[2] * c2, hs = k[2] * s2;
        const smc_real H11 = k[0] + SMC_LIT(2.0) * hc, H12 = k[1] + hc, H22 = k[1];
        const smc_real g2 = k[4] * c12;
        t[0] = H11 * a[0] + H12 * a[1] - hs * (SMC_LIT(2.0) * qd[0] + qd[1]) * qd[1] + k[3] * c1 + g2;
        t[1] = H12 * a[0] + H22 * a[1] + hs * qd[0] * qd[0] + g2;
    }
    if (!fin(t, 2)) return HL_E_NONFINITE;
    for (i = 0; i < 2; ++i) {
        h->z[i] += dt * h->k2[i] * sgn(s[i]);
        tau_out[i] = t[i];
    }
    return HL_OK;
}

int hl_adaptive_setup(hl_adaptive *h, const SMC_FN(chain) *model, const SMC_FN(adaptive_params) *ap)
{
    int i;
    if (!paper_chain(model) || model->g != SMC_LIT(0.0) || SMC_MACRO(NTHETA_BASE) != 3) return HL_E_UNSUPPORTED;
    for (i = 0; i < 2; ++i) {
        if (!(ap->c[i] > SMC_LIT(0.0) && ap->k[i] > SMC_LIT(0.0) && ap->ks[i] >= SMC_LIT(0.0) &&
              ap->phi[i] > SMC_LIT(0.0) && ap->tau_max[i] == SMC_LIT(0.0) && isfinite(ap->c[i]) &&
              isfinite(ap->k[i]) && isfinite(ap->ks[i]) && isfinite(ap->phi[i]))) {
            return HL_E_PARAM;
        }
        h->c[i] = ap->c[i];
        h->kk[i] = ap->k[i];
        h->ks[i] = ap->ks[i];
        h->inv_phi[i] = SMC_LIT(1.0) / ap->phi[i];
    }
    for (i = 0; i < 3; ++i) {
        if (!(ap->gamma[i] > SMC_LIT(0.0) && isfinite(ap->gamma[i]) && ap->lo[i] < ap->hi[i] &&
              (i >= 2 || ap->lo[i] > SMC_LIT(0.0)) && ap->theta0[i] >= ap->lo[i] && ap->theta0[i] <= ap->hi[i])) {
            return HL_E_PARAM;
        }
        h->gamma[i] = ap->gamma[i];
        h->lo[i] = ap->lo[i];
        h->hi[i] = ap->hi[i];
        h->theta[i] = ap->theta0[i];
    }
    h->l1 = model->l[0];
    h->ready = 1;
    return HL_OK;
}

int hl_adaptive_step(hl_adaptive *h, const SMC_FN(input) *in, smc_real dt, smc_real tau_out[2])
{
    smc_real s[2], qdr[2], qddr[2], y01, y02, y12, t[2], th[3];
    int i, st = step_check(h->ready, h->theta, 3, in, dt);
    if (st != HL_OK) return st;
    for (i = 0; i < 2; ++i) {
        const smc_real e = in->q[i] - in->q_ref[i], ed = in->qd[i] - in->qd_ref[i];
        s[i] = ed + h->c[i] * e;
        qdr[i] = in->qd_ref[i] - h->c[i] * e;
        qddr[i] = in->qdd_ref[i] - h->c[i] * ed;
    }
    {
        /* Y = [[qddr1, qddr1 + qddr2, y02], [0, qddr1 + qddr2, y12]] for [J1, J2, beta2] */
        const smc_real lc = h->l1 * SMC_COS(in->q[1]), ls = h->l1 * SMC_SIN(in->q[1]);
        const smc_real *qd = in->qd;
        y01 = qddr[0] + qddr[1];
        y02 = lc * (SMC_LIT(2.0) * qddr[0] + qddr[1]) - ls * (qd[1] * qdr[0] + qd[0] * qdr[1] + qd[1] * qdr[1]);
        y12 = lc * qddr[0] + ls * qd[0] * qdr[0];
        t[0] = qddr[0] * h->theta[0] + y01 * h->theta[1] + y02 * h->theta[2];
        t[1] = y01 * h->theta[1] + y12 * h->theta[2];
    }
    for (i = 0; i < 2; ++i) {
        smc_real r = s[i] * h->inv_phi[i];
        r = r > SMC_LIT(1.0) ? SMC_LIT(1.0) : (r < SMC_LIT(-1.0) ? SMC_LIT(-1.0) : r);
        t[i] -= h->kk[i] * s[i] + h->ks[i] * r;
    }
    th[0] = h->theta[0] - dt * h->gamma[0] * (qddr[0] * s[0]);
    th[1] = h->theta[1] - dt * h->gamma[1] * (y01 * (s[0] + s[1]));
    th[2] = h->theta[2] - dt * h->gamma[2] * (y02 * s[0] + y12 * s[1]);
    for (i = 0; i < 3; ++i) {
        th[i] = th[i] < h->lo[i] ? h->lo[i] : (th[i] > h->hi[i] ? h->hi[i] : th[i]);
    }
    if (!(fin(t, 2) && fin(th, 3))) return HL_E_NONFINITE;
    for (i = 0; i < 3; ++i) h->theta[i] = th[i];
    tau_out[0] = t[0];
    tau_out[1] = t[1];
    return HL_OK;
}
