/* smc_runtime.c -- hand-written support shared by every generated smcN library. */
#include "smc_runtime.h"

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
    "a chain field folded into constants at generation does not hold its default (regenerate with --no-fold)",
    "an encoder angle moved further in one sample than the encoder can at the speed limit"
};

const char *smc_status_str(int status)
{
    if (status < 0 || status >= SMC_STATUS_COUNT) {
        return "unknown status";
    }
    return smc_status_text[status];
}

const char *smc_switching_str(int switching)
{
    switch (switching) {
    case SMC_SWITCHING_LYAPUNOV: return "lyapunov";
    case SMC_SWITCHING_PAPER_LITERAL: return "paper-literal";
    case SMC_SWITCHING_STEP3: return "step3";
    default: return "unknown";
    }
}

const char *smc_law_str(int law)
{
    switch (law) {
    case SMC_LAW_DSMC: return "dsmc";
    case SMC_LAW_SMC_SGN: return "smc-sgn";
    case SMC_LAW_SMC_SAT: return "smc-sat";
    case SMC_LAW_SMC_TANH: return "smc-tanh";
    case SMC_LAW_CT: return "ct";
    case SMC_LAW_STA: return "sta";
    default: return "unknown";
    }
}

smc_real smc_sgn(smc_real x)
{
    if (x > SMC_LIT(0.0)) {
        return SMC_LIT(1.0);
    }
    if (x < SMC_LIT(0.0)) {
        return SMC_LIT(-1.0);
    }
    return SMC_LIT(0.0);
}

smc_real smc_sat(smc_real x, smc_real limit)
{
    if (!(limit > SMC_LIT(0.0))) {
        return x;
    }
    if (x > limit) {
        return limit;
    }
    if (x < -limit) {
        return -limit;
    }
    return x;
}

int smc_all_finite(const smc_real *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(x[i])) {
            return 0;
        }
    }
    return 1;
}

int smc_all_positive(const smc_real *x, int n, int allow_zero)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(x[i])) {
            return 0;
        }
        if (allow_zero ? !(x[i] >= SMC_LIT(0.0)) : !(x[i] > SMC_LIT(0.0))) {
            return 0;
        }
    }
    return 1;
}

int smc_all_sign(const smc_real *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!(x[i] == SMC_LIT(1.0) || x[i] == SMC_LIT(-1.0))) {
            return 0;
        }
    }
    return 1;
}
