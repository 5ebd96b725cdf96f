/* smc_runtime.c -- hand-written support shared by every generated smcN library.
 *
 * Written to MISRA C:2012 as cppcheck's MISRA addon checks it (smcgen's docs/misra.md): one exit
 * per function, explicit precedence, objects at the narrowest scope. */
#include "smc_runtime.h"

const char *smc_status_str(int status)
{
    static const char *const smc_status_text[SMC_STATUS_COUNT] = {
        "ok",
        "a required pointer argument is NULL",
        "dt is not finite or not > 0",
        "a measured signal or reference is not finite",
        "a parameter is not finite or out of range",
        "unknown switching reading, or not compiled in",
        "the inertia matrix is not positive definite",
        "the controller state is not finite, or the controller was not set up",
        "a computed result is not finite",
        "unknown control law, or not compiled in",
        "params.model is not the nominal model baked in at generation (--specialize)",
        "a chain field folded at generation does not hold its default (regenerate with --no-fold)",
        "an encoder angle moved further in one sample than the encoder can at the speed limit"
    };
    const char *text = "unknown status";
    if ((status >= 0) && (status < SMC_STATUS_COUNT)) {
        text = smc_status_text[status];
    }
    return text;
}

const char *smc_switching_str(int switching)
{
    const char *name;
    switch (switching) {
    case SMC_SWITCHING_LYAPUNOV:
        name = "lyapunov";
        break;
    case SMC_SWITCHING_PAPER_LITERAL:
        name = "paper-literal";
        break;
    case SMC_SWITCHING_STEP3:
        name = "step3";
        break;
    default:
        name = "unknown";
        break;
    }
    return name;
}

const char *smc_law_str(int law)
{
    const char *name;
    switch (law) {
    case SMC_LAW_DSMC:
        name = "dsmc";
        break;
    case SMC_LAW_SMC_SGN:
        name = "smc-sgn";
        break;
    case SMC_LAW_SMC_SAT:
        name = "smc-sat";
        break;
    case SMC_LAW_SMC_TANH:
        name = "smc-tanh";
        break;
    case SMC_LAW_CT:
        name = "ct";
        break;
    case SMC_LAW_STA:
        name = "sta";
        break;
    default:
        name = "unknown";
        break;
    }
    return name;
}

smc_real smc_sgn(smc_real x)
{
    smc_real s = SMC_LIT(0.0); /* also for x = 0 and NaN */
    if (x > SMC_LIT(0.0)) {
        s = SMC_LIT(1.0);
    } else if (x < SMC_LIT(0.0)) {
        s = SMC_LIT(-1.0);
    } else {
        /* s stays 0 */
    }
    return s;
}

smc_real smc_sat(smc_real x, smc_real limit)
{
    smc_real y = x; /* also when limit <= 0 or NaN: no limit */
    if (limit > SMC_LIT(0.0)) {
        if (x > limit) {
            y = limit;
        } else if (x < -limit) {
            y = -limit;
        } else {
            /* y stays x */
        }
    }
    return y;
}

int smc_all_finite(const smc_real *x, int n)
{
    int ok = 1;
    int i;
    for (i = 0; (i < n) && (ok != 0); ++i) {
        if (!isfinite(x[i])) {
            ok = 0;
        }
    }
    return ok;
}

int smc_all_positive(const smc_real *x, int n, int allow_zero)
{
    int ok = 1;
    int i;
    for (i = 0; (i < n) && (ok != 0); ++i) {
        if (!isfinite(x[i])) {
            ok = 0;
        } else if (allow_zero != 0) {
            if (!(x[i] >= SMC_LIT(0.0))) {
                ok = 0;
            }
        } else {
            if (!(x[i] > SMC_LIT(0.0))) {
                ok = 0;
            }
        }
    }
    return ok;
}

int smc_all_sign(const smc_real *x, int n)
{
    int ok = 1;
    int i;
    for (i = 0; (i < n) && (ok != 0); ++i) {
        if (!((x[i] == SMC_LIT(1.0)) || (x[i] == SMC_LIT(-1.0)))) {
            ok = 0;
        }
    }
    return ok;
}

int smc_protect(int n, smc_real dt, const smc_real *z, const smc_real *tau_max,
                const smc_real *z_max, int freeze, smc_real *o)
{
    smc_real t0 = SMC_LIT(0.0); /* sum of x * 0: 0 exactly when every x is finite */
    int hold = 0;
    int i;
    if ((freeze != 0) && (tau_max != NULL)) {
        for (i = 0; i < n; ++i) {
            if (SMC_FABS(o[(3 * n) + i]) > tau_max[i]) {
                hold = 1;
            }
        }
    }
    for (i = 0; i < n; ++i) {
        /* z + 0 while held: the kernels' z + (hold ? 0 : dt z') */
        smc_real x = z[i] + ((hold != 0) ? SMC_LIT(0.0) : (dt * o[(4 * n) + i]));
        const smc_real u = o[(3 * n) + i];
        if (z_max != NULL) {
            x = (x > -z_max[i]) ? x : -z_max[i];
            x = (x < z_max[i]) ? x : z_max[i];
        }
        o[i] = x;
        t0 += ((x * SMC_LIT(0.0)) + (o[n + i] * SMC_LIT(0.0))) +
              ((o[(2 * n) + i] * SMC_LIT(0.0)) + (u * SMC_LIT(0.0)));
        if (tau_max != NULL) {
            const smc_real v = (u > -tau_max[i]) ? u : -tau_max[i];
            o[(4 * n) + i] = (v < tau_max[i]) ? v : tau_max[i];
        }
    }
    return (t0 == SMC_LIT(0.0)) ? 1 : 0;
}

int smc_protect_all(int n, smc_real dt, const smc_real *z, const smc_real *lim, smc_real *o)
{
    smc_real t0 = SMC_LIT(0.0); /* sum of x * 0: 0 exactly when every x is finite */
    smc_real step = dt;         /* 0 while held (dt > 0 otherwise) */
    int i;
    if (lim[2 * n] > SMC_LIT(0.0)) {
        for (i = 0; i < n; ++i) {
            if (SMC_FABS(o[(3 * n) + i]) > lim[i]) {
                step = SMC_LIT(0.0);
            }
        }
    }
    for (i = 0; i < n; ++i) {
        smc_real *q = &o[i]; /* the joint's entry of the first block */
        const smc_real u = q[3 * n];
        const smc_real zm = lim[n + i];
        const smc_real tm = lim[i];
        smc_real d = q[4 * n] * step;
        smc_real x;
        if (step == SMC_LIT(0.0)) { /* z + 0 while held (not z + 0 z', which is NaN for z' NaN) */
            d = SMC_LIT(0.0);
        }
        x = z[i] + d;
        if (x > zm) {
            x = zm;
        } else if (!(x > -zm)) { /* a NaN too, as the max-then-min selects */
            x = -zm;
        } else {
            /* x within the bound */
        }
        q[0] = x;
        t0 += ((x * SMC_LIT(0.0)) + (q[n] * SMC_LIT(0.0))) +
              ((q[2 * n] * SMC_LIT(0.0)) + (u * SMC_LIT(0.0)));
        x = u;
        if (x > tm) {
            x = tm;
        } else if (!(x > -tm)) {
            x = -tm;
        } else {
            /* x within the limit */
        }
        q[4 * n] = x;
    }
    return (t0 == SMC_LIT(0.0)) ? 1 : 0;
}
