/* smc_runtime.h -- hand-written support shared by every generated smcN library.
 *
 * Scalar type, literal and math macros, status codes with a message table, sgn/sat
 * helpers and input validation.  C99, no heap, no globals that hold state, no stdio.
 *
 * Precision: double by default; compile with -DSMC_REAL_FLOAT for float.  In float mode
 * every literal carries an f suffix (SMC_LIT) and every math call is the float one
 * (sinf, cosf, ...), so the code is clean under -Wdouble-promotion -Wfloat-conversion.
 */
#ifndef SMC_RUNTIME_H
#define SMC_RUNTIME_H

#include <math.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#ifdef SMC_REAL_FLOAT
typedef float smc_real;
#define SMC_LIT(x) x##f
#define SMC_SIN sinf
#define SMC_COS cosf
#define SMC_TAN tanf
#define SMC_SQRT sqrtf
#define SMC_FABS fabsf
#define SMC_EXP expf
#define SMC_LOG logf
#define SMC_TANH tanhf
#define SMC_FMIN fminf
#define SMC_FMAX fmaxf
#define SMC_POW powf
#define SMC_FLOOR floorf
#define SMC_CEIL ceilf
#define SMC_INF HUGE_VALF
#else
typedef double smc_real;
#define SMC_LIT(x) x
#define SMC_SIN sin
#define SMC_COS cos
#define SMC_TAN tan
#define SMC_SQRT sqrt
#define SMC_FABS fabs
#define SMC_EXP exp
#define SMC_LOG log
#define SMC_TANH tanh
#define SMC_FMIN fmin
#define SMC_FMAX fmax
#define SMC_POW pow
#define SMC_FLOOR floor
#define SMC_CEIL ceil
#define SMC_INF HUGE_VAL
#endif

/* Length of a work array whose CasADi size macro may be 0 (C has no empty arrays). */
#define SMC_WORK_LEN(sz) ((((sz) > 0)) ? (sz) : 1)

/* Status codes: 0 is success, errors count up from 1 (see smc_status_str).  The constants of
 * this and the enumerations below are of an anonymous enum, so that they are plain int
 * constants (MISRA C:2012 Appendix D: essentially signed) and compare with the int that every
 * function returns and params holds; the type names are int for the same reason. */
enum {
    SMC_OK = 0,
    SMC_E_NULL = 1,         /* a required pointer argument is NULL */
    SMC_E_DT = 2,           /* dt is not finite or not > 0 */
    SMC_E_INPUT = 3,        /* a measured signal or reference is not finite */
    SMC_E_PARAM = 4,        /* a parameter is not finite or out of range */
    SMC_E_SWITCHING = 5,    /* unknown switching reading, or not compiled in */
    SMC_E_NOT_PD = 6,       /* the inertia matrix is not positive definite */
    SMC_E_STATE = 7,        /* the state is not finite, or the controller not set up */
    SMC_E_NONFINITE = 8,    /* a computed result is not finite (overflow) */
    SMC_E_LAW = 9,          /* unknown control law, or not compiled in */
    SMC_E_SPECIALIZED = 10, /* params.model is not the model baked in (--specialize) */
    SMC_E_FOLDED = 11,      /* a chain field folded at generation is not its default */
    SMC_E_JUMP = 12         /* an encoder angle moved more in one sample than its speed limit */
};
typedef int smc_status;

#define SMC_STATUS_COUNT 13

/* Control laws (params.law). */
enum {
    SMC_LAW_DSMC = 0,     /* dynamic sliding mode (paper eqs. 13-15); reading in params.switching */
    SMC_LAW_SMC_SGN = 1,  /* conventional sliding mode (eqs. 5-6), S = e' + c e, sgn(S) */
    SMC_LAW_SMC_SAT = 2,  /* the same with a boundary layer sat(S / phi) */
    SMC_LAW_SMC_TANH = 3, /* the same with tanh(S / phi) */
    SMC_LAW_CT = 4,       /* computed torque alone (tau_sw = 0) */
    SMC_LAW_STA = 5       /* super-twisting on S = e' + c e: k1 in kv, k2 in w, k3 in kp */
};
typedef int smc_law;

#define SMC_LAW_COUNT 6

/* Switching readings of the paper's tau_sw (smcgen's docs/conventions.md). */
enum {
    SMC_SWITCHING_LYAPUNOV = 0,      /* tau_sw = -H0(q) z,  z' = sgn(S) W         */
    SMC_SWITCHING_PAPER_LITERAL = 1, /* tau_sw = -z,        z' = sgn(S) (H0(q) W) */
    SMC_SWITCHING_STEP3 = 2          /* tau_sw = -z,        z' = H0(q) (sgn(S) W) */
};
typedef int smc_switching;

/* State estimators (smcN_estimator_params.method; smcN_estimate, docs/estimator.md). */
enum {
    SMC_ESTIMATOR_ESO = 0, /* extended-state observer on the nominal model, exact discrete poles */
    SMC_ESTIMATOR_RED = 1  /* Levant's robust exact differentiator (order 2) on the nominal model */
};
typedef int smc_estimator_method;

/* Text of a status code, for logs; never NULL. */
const char *smc_status_str(int status);

/* Name of a switching reading ("lyapunov", ...); "unknown" when out of range. */
const char *smc_switching_str(int switching);

/* Name of a control law ("dsmc", "smc-sgn", ...); "unknown" when out of range. */
const char *smc_law_str(int law);

/* sgn with sgn(0) = 0 (paper eq. 7); NaN maps to 0. */
smc_real smc_sgn(smc_real x);

/* Clamp x to [-limit, limit]; limit <= 0 means no limit. */
smc_real smc_sat(smc_real x, smc_real limit);

/* 1 when all n values are finite, else 0. */
int smc_all_finite(const smc_real *x, int n);

/* 1 when all n values are finite and > 0 (or >= 0 when allow_zero), else 0. */
int smc_all_positive(const smc_real *x, int n, int allow_zero);

/* 1 when all n values are exactly +1 or -1 (a joint sense), else 0. */
int smc_all_sign(const smc_real *x, int n);

/* The protections of a controller step over its n joints, in place on o, five blocks of n:
 * z[k+1] (written), s, tau_sw, tau before the limit, z' (read, then overwritten by tau).
 * z[k+1] = z + dt z', clipped to [-z_max, z_max] unless z_max is NULL; z' counts as 0 for every
 * joint while one saturates (|tau| > tau_max) when freeze != 0; tau = the fourth block clipped
 * to [-tau_max, tau_max], unless tau_max is NULL (then the fourth block is tau, and freeze has
 * no effect).  A clip is a max then a min, x > lo ? x : lo then x < hi ? x : hi: the selects of
 * the CasADi kernels, bit for bit (limits of +inf pass x through).  Returns 1 when the first
 * four blocks (z[k+1] to the fourth) are finite, else 0: a NaN or inf in the fourth block is
 * caught before its clip, which would turn it into the limit. */
int smc_protect(int n, smc_real dt, const smc_real *z, const smc_real *tau_max,
                const smc_real *z_max, int freeze, smc_real *o);

/* smc_protect with every protection compiled in, the limits as one block lim of 2 n + 1:
 * tau_max (n, > 0 or +inf), z_max (n, > 0 or +inf), freeze (1: hold z' while a joint
 * saturates when > 0), as smcN_ctrl.pk holds them; dt > 0.  The same results as
 * smc_protect(n, dt, z, lim, &lim[n], lim[2 n] > 0, o), bit for bit, NaN included (each clip
 * tests x > hi first, then !(x > -hi), which gives what the max-then-min selects give for
 * every x and every limit > 0), in less code: no NULL tests, one limit pointer. */
int smc_protect_all(int n, smc_real dt, const smc_real *z, const smc_real *lim, smc_real *o);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* SMC_RUNTIME_H */
