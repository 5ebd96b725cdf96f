/* hand_laws.h -- hand-written super-twisting and adaptive steps for the paper's two-link arm, to
 * measure the generated smcN_step (law SMC_LAW_STA) and smcN_adaptive_step against
 * (docs/laws.md; tools/cortexm/laws_count.py).
 *
 * What a careful engineer writes by hand for n = 2, paper links (relative angles, gravity g
 * along -y), the link constants folded once by the setup:
 *   super-twisting  s = ed + c e, u = -k1 sqrt|s| sgn(s) - k3 s - z, tau = ID(q, qd, qdd_ref - c ed + u),
 *                   z_next = z + dt k2 sgn(s)          (tau_max, z_max, freeze off)
 *   adaptive        s = ed + c e, qdr = qd_ref - c e, qddr = qdd_ref - c ed,
 *                   tau = Y(q, qd, qdr, qddr) theta - k s - ks sat(s / phi) (no limit),
 *                   theta_next = clip(theta - dt gamma Y^T s, lo, hi), theta = [J1, J2, beta2] (g = 0)
 * Same contract as the generated functions for what they support: parameters validated once,
 * the step checks its inputs, dt and state, and its outputs (finite); on an error the state is
 * untouched.  Compile with -DSMC_N=2 -I<generated>/n2 -Iruntime_c.
 */
#ifndef HAND_LAWS_H
#define HAND_LAWS_H

#include "smc_n.h"

enum { HL_OK = 0, HL_E_PARAM = 1, HL_E_UNSUPPORTED = 2, HL_E_STATE = 3, HL_E_INPUT = 4, HL_E_NONFINITE = 5 };

typedef struct {
    smc_real k[5];                 /* J1 + J2, J2, l1 b2, g b1, g b2 (as hand_ctrl.c) */
    smc_real c[2], k1[2], k2[2], k3[2];
    smc_real z[2];
    int ready;
} hl_sta;

typedef struct {
    smc_real l1;
    smc_real c[2], kk[2], ks[2], inv_phi[2];
    smc_real gamma[3], lo[3], hi[3];
    smc_real theta[3];
    int ready;
} hl_adaptive;

int hl_sta_setup(hl_sta *h, const SMC_FN(params) *p);
int hl_sta_step(hl_sta *h, const SMC_FN(input) *in, smc_real dt, smc_real tau_out[2]);
int hl_adaptive_setup(hl_adaptive *h, const SMC_FN(chain) *model, const SMC_FN(adaptive_params) *ap);
int hl_adaptive_step(hl_adaptive *h, const SMC_FN(input) *in, smc_real dt, smc_real tau_out[2]);

#endif /* HAND_LAWS_H */
