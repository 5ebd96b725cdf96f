/* hand_ctrl.h -- a hand-written controller (setup + step) to measure the generated one against.
 *
 * What a careful engineer would write by hand for the dynamic sliding mode law, switching
 * reading 'lyapunov', on the paper's planar chain (link i: length l, mass m, centre of mass lc
 * along the link, inertia I about it; gravity g along -y; relative joint angles):
 *   e = q - q_ref, ed = qd - qd_ref, a = qdd_ref - Kv ed - Kp e - z
 *   tau    = sat(H0(q) a + C(q, qd) qd + G0(q), tau_max)  = sat(ID(q, qd, a), tau_max)
 *   tau_sw = -H0(q) z
 *   s      = (qdd - qdd_ref) + Kv ed + Kp e       (measured qdd)
 *   z_next = clamp(z + dt z', z_max),  z' = sgn(s) W  but all 0 while a joint saturates if
 *            freeze_on_saturation is 1 (the clip holds a joint at its bound pushing outwards): the
 *            generated library's protections, set at run time as there, each compiled in
 *            exactly when the library has it (HAND_Z_MAX, HAND_FREEZE; else it must be off)
 * Two implementations of ID, chosen at compile time:
 *   - n = 2 (unless HAND_RNEA is defined): the textbook closed form, the link constants folded
 *     once by hand_setup;
 *   - otherwise an O(n) recursive Newton-Euler in the world frame on cumulative angles (one
 *     sin/cos pair per link), which also carries H0 z in the same pass.
 * Same contract as smcN_setup / smcN_step for what it supports: parameters validated once,
 * the step checks what can change per call (inputs, z and dt finite, dt > 0) and its outputs
 * (finite), leaves the state untouched on an error and writes the safe torque 0.
 *
 * Reads the generated library's types (compile with -DSMC_N=n -I<generated>/n<n> -Iruntime_c) so that
 * both controllers are set up from the same smcN_params and fed the same smcN_input; the
 * general link terms the generated library supports (gx, lcy, offset, sense) must be at the
 * paper's values (0, 0, 0, +1), and the law dsmc with reading lyapunov: hand_setup returns
 * HAND_E_UNSUPPORTED otherwise.  smc_real: float or double.
 */
#ifndef HAND_CTRL_H
#define HAND_CTRL_H

#include "smc_n.h"

#define HAND_NQ SMC_N

/* The protections of the library it is measured against, as that library compiled them in
 * (smcgen generate --protections): a protection left out there is left out here too. */
#define HAND_Z_MAX SMC_MACRO(HAS_Z_MAX)
#define HAND_FREEZE SMC_MACRO(HAS_FREEZE)

#if HAND_NQ == 2 && !defined(HAND_RNEA)
#define HAND_CLOSED_FORM 1
#else
#define HAND_CLOSED_FORM 0
#endif

enum { HAND_OK = 0, HAND_E_PARAM = 1, HAND_E_UNSUPPORTED = 2, HAND_E_STATE = 3, HAND_E_INPUT = 4,
       HAND_E_NONFINITE = 5 };

typedef struct {
#if HAND_CLOSED_FORM
    smc_real k[5];                 /* J1 + J2, J2, l1 b2, g b1, g b2 (see hand_ctrl.c) */
#else
    smc_real l[HAND_NQ], m[HAND_NQ], mlc[HAND_NQ], J[HAND_NQ]; /* m lc, I + m lc^2 */
    smc_real g;
#endif
    smc_real kp[HAND_NQ], kv[HAND_NQ], w[HAND_NQ];
    smc_real tau_max[HAND_NQ];     /* +inf: no limit */
#if HAND_Z_MAX
    smc_real z_max[HAND_NQ];       /* +inf: no bound */
#endif
#if HAND_FREEZE
    int freeze;                    /* 1: hold z while a joint saturates */
#endif
    smc_real z[HAND_NQ];           /* switching state */
    smc_real s[HAND_NQ], tau_sw[HAND_NQ], tau[HAND_NQ]; /* outputs of the last good step */
    int ready;
} hand_ctrl;

/* Validate and fold the parameters, z = 0.  On an error c is left as it was. */
int hand_setup(hand_ctrl *c, const SMC_FN(params) *p);

/* One controller step; HAND_OK, or an error with the state untouched and tau_out = 0. */
int hand_step(hand_ctrl *c, const SMC_FN(input) *in, smc_real dt, smc_real tau_out[HAND_NQ]);

#endif /* HAND_CTRL_H */
