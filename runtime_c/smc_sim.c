/* smc_sim.c -- closed-loop simulation program for any generated smcN library (host only).
 *
 * Build (N = number of links; the generated folder on the include path):
 *   cc -std=c99 -O2 -DSMC_N=2 -Igenerated/n2 runtime_c/smc_sim.c generated/n2/smc2.c \
 *      generated/n2/smc2_kernels.c generated/n2/smc_runtime.c -lm -o smc_sim2
 *
 * Runs the RK4 closed loop (smcN_sim_step) from q(t0) = q0, q'(t0) = qd0, z = 0 with the
 * reference q_d,i(t) = c_i + a_i sin(omega t) and disturbance d_i(t) = D_i sin(omega_d t),
 * and writes CSV: t, q1..qn, dq1..dqn, tau1..taun, tausw1..tauswn, s1..sn, one row per step
 * from t0 (rows k = 0 .. round(T/dt), t_k = t0 + k dt), numbers as %.17g.
 *
 * Options (lists are comma-separated, n values each unless said):
 *   --nominal l..,m..,lc..,I..,g   (4n+1 values)   --actual (same layout)
 *   --kp --kv --w --tau-max --c --phi --z-max
 *   --law dsmc|smc-sgn|smc-sat|smc-tanh|ct   --switching lyapunov|paper-literal|step3
 *   --freeze 0|1 (hold z while a joint saturates)
 *   --dt S --T S --t0 S            --q0 --qd0
 *   --ref-c --ref-a --ref-omega X  --dist --dist-omega X
 *   --out FILE (default: stdout)
 * Exit status: 0 ok, 2 bad arguments, 3 the library reported an error (message on stderr).
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef SMC_N
#error "define SMC_N (number of links) when compiling smc_sim.c"
#endif

#define SMC_CAT_(a, b) a##b
#define SMC_CAT(a, b) SMC_CAT_(a, b)
#define SMC_STR_(x) #x
#define SMC_STR(x) SMC_STR_(x)
#define SMC_PFX SMC_CAT(SMC_CAT(smc, SMC_N), _)
#define SMC_FN(name) SMC_CAT(SMC_PFX, name)

#include SMC_STR(SMC_CAT(smc, SMC_N).h)

#define NQ SMC_N

typedef SMC_FN(params) params_t;
typedef SMC_FN(chain) chain_t;
typedef SMC_FN(sim_state) sim_state_t;
typedef SMC_FN(sim_input) sim_input_t;
typedef SMC_FN(sim_output) sim_output_t;

static int parse_list(const char *opt, const char *text, double *out, int n)
{
    int k = 0;
    const char *p = text;
    while (k < n) {
        char *end;
        errno = 0;
        out[k] = strtod(p, &end);
        if (end == p || errno == ERANGE) {
            fprintf(stderr, "smc_sim: error: %s: bad number in '%s'\n", opt, text);
            return 0;
        }
        ++k;
        p = end;
        if (*p == ',') {
            ++p;
        } else {
            break;
        }
    }
    if (k != n || *p != '\0') {
        fprintf(stderr, "smc_sim: error: %s needs %d comma-separated numbers, got '%s'\n", opt, n, text);
        return 0;
    }
    return 1;
}

static void set_chain(chain_t *c, const double *v)
{
    int i;
    for (i = 0; i < NQ; ++i) {
        c->l[i] = (smc_real)v[i];
        c->m[i] = (smc_real)v[NQ + i];
        c->lc[i] = (smc_real)v[2 * NQ + i];
        c->I[i] = (smc_real)v[3 * NQ + i];
    }
    c->g = (smc_real)v[4 * NQ];
}

typedef struct {
    double c[NQ], a[NQ], omega, D[NQ], omega_d;
} case_t;

static void reference_at(const case_t *cs, double t, SMC_FN(reference) *r, smc_real d[NQ])
{
    int i;
    double sw = sin(cs->omega * t), cw = cos(cs->omega * t), sd = sin(cs->omega_d * t);
    for (i = 0; i < NQ; ++i) {
        r->q[i] = (smc_real)(cs->c[i] + cs->a[i] * sw);
        r->qd[i] = (smc_real)(cs->a[i] * cs->omega * cw);
        r->qdd[i] = (smc_real)(-cs->a[i] * cs->omega * cs->omega * sw);
        d[i] = (smc_real)(cs->D[i] * sd);
    }
}

static void write_row(FILE *f, double t, const sim_state_t *x, const sim_output_t *o)
{
    int i;
    fprintf(f, "%.17g", t);
    for (i = 0; i < NQ; ++i) fprintf(f, ",%.17g", (double)x->q[i]);
    for (i = 0; i < NQ; ++i) fprintf(f, ",%.17g", (double)x->qd[i]);
    for (i = 0; i < NQ; ++i) fprintf(f, ",%.17g", (double)o->tau[i]);
    for (i = 0; i < NQ; ++i) fprintf(f, ",%.17g", (double)o->tau_sw[i]);
    for (i = 0; i < NQ; ++i) fprintf(f, ",%.17g", (double)o->s[i]);
    fputc('\n', f);
}

int main(int argc, char **argv)
{
    params_t params;
    chain_t plant;
    case_t cs;
    sim_state_t x;
    double v[4 * NQ + 1], tmp[NQ];
    double dt = 1e-3, T = 10.0, t0 = 0.0, one;
    const char *out_path = NULL;
    FILE *out;
    long k, steps;
    int i, st, have_nominal = 0, have_actual = 0;

    memset(&params, 0, sizeof(params));
    memset(&plant, 0, sizeof(plant));
    memset(&x, 0, sizeof(x));
    for (i = 0; i < NQ; ++i) {
        cs.c[i] = 1.0;
        cs.a[i] = (i % 2 == 0) ? 0.2 : -0.2;
        cs.D[i] = 0.5;
        params.kp[i] = (smc_real)4.0;
        params.kv[i] = (smc_real)4.0;
        params.w[i] = (smc_real)1.0;
        params.c[i] = (smc_real)2.0;
        params.phi[i] = (smc_real)0.05;
    }
    cs.omega = 3.14159265358979323846;
    cs.omega_d = cs.omega;
    params.switching = SMC_SWITCHING_LYAPUNOV;

    for (i = 1; i < argc; ++i) {
        const char *opt = argv[i];
        const char *val = (i + 1 < argc) ? argv[i + 1] : NULL;
        if (!val) {
            fprintf(stderr, "smc_sim: error: option %s needs a value\n", opt);
            return 2;
        }
        ++i;
        if (!strcmp(opt, "--nominal") || !strcmp(opt, "--actual")) {
            if (!parse_list(opt, val, v, 4 * NQ + 1)) return 2;
            if (opt[2] == 'n') {
                set_chain(&params.model, v);
                have_nominal = 1;
            } else {
                set_chain(&plant, v);
                have_actual = 1;
            }
        } else if (!strcmp(opt, "--kp") || !strcmp(opt, "--kv") || !strcmp(opt, "--w") ||
                   !strcmp(opt, "--tau-max") || !strcmp(opt, "--q0") || !strcmp(opt, "--qd0") ||
                   !strcmp(opt, "--c") || !strcmp(opt, "--phi") || !strcmp(opt, "--z-max")) {
            int j;
            if (!parse_list(opt, val, tmp, NQ)) return 2;
            for (j = 0; j < NQ; ++j) {
                smc_real r = (smc_real)tmp[j];
                if (!strcmp(opt, "--kp")) params.kp[j] = r;
                else if (!strcmp(opt, "--kv")) params.kv[j] = r;
                else if (!strcmp(opt, "--w")) params.w[j] = r;
                else if (!strcmp(opt, "--tau-max")) params.tau_max[j] = r;
                else if (!strcmp(opt, "--c")) params.c[j] = r;
                else if (!strcmp(opt, "--phi")) params.phi[j] = r;
                else if (!strcmp(opt, "--z-max")) params.z_max[j] = r;
                else if (!strcmp(opt, "--q0")) x.q[j] = r;
                else x.qd[j] = r;
            }
        } else if (!strcmp(opt, "--ref-c")) {
            if (!parse_list(opt, val, cs.c, NQ)) return 2;
        } else if (!strcmp(opt, "--ref-a")) {
            if (!parse_list(opt, val, cs.a, NQ)) return 2;
        } else if (!strcmp(opt, "--dist")) {
            if (!parse_list(opt, val, cs.D, NQ)) return 2;
        } else if (!strcmp(opt, "--ref-omega") || !strcmp(opt, "--dist-omega") || !strcmp(opt, "--dt") ||
                   !strcmp(opt, "--T") || !strcmp(opt, "--t0")) {
            if (!parse_list(opt, val, &one, 1)) return 2;
            if (!strcmp(opt, "--ref-omega")) cs.omega = one;
            else if (!strcmp(opt, "--dist-omega")) cs.omega_d = one;
            else if (!strcmp(opt, "--dt")) dt = one;
            else if (!strcmp(opt, "--T")) T = one;
            else t0 = one;
        } else if (!strcmp(opt, "--switching")) {
            if (!strcmp(val, "lyapunov")) params.switching = SMC_SWITCHING_LYAPUNOV;
            else if (!strcmp(val, "paper-literal")) params.switching = SMC_SWITCHING_PAPER_LITERAL;
            else if (!strcmp(val, "step3")) params.switching = SMC_SWITCHING_STEP3;
            else {
                fprintf(stderr, "smc_sim: error: unknown switching reading '%s'\n", val);
                return 2;
            }
        } else if (!strcmp(opt, "--law")) {
            int l;
            for (l = 0; l < SMC_LAW_COUNT; ++l) {
                if (!strcmp(val, smc_law_str(l))) break;
            }
            if (l == SMC_LAW_COUNT) {
                fprintf(stderr, "smc_sim: error: unknown law '%s'\n", val);
                return 2;
            }
            params.law = l;
        } else if (!strcmp(opt, "--freeze")) {
            if (strcmp(val, "0") && strcmp(val, "1")) {
                fprintf(stderr, "smc_sim: error: --freeze takes 0 or 1\n");
                return 2;
            }
            params.freeze_on_saturation = val[0] == '1';
        } else if (!strcmp(opt, "--out")) {
            out_path = val;
        } else {
            fprintf(stderr, "smc_sim: error: unknown option %s\n", opt);
            return 2;
        }
    }
    if (!have_nominal) {
        fprintf(stderr, "smc_sim: error: --nominal is required\n");
        return 2;
    }
    if (!have_actual) {
        plant = params.model;
    }
    if (!(dt > 0.0) || !(T >= 0.0) || !isfinite(t0) || !isfinite(T) || !isfinite(dt)) {
        fprintf(stderr, "smc_sim: error: need dt > 0, T >= 0, finite t0\n");
        return 2;
    }
    {
        SMC_FN(state) probe;
        st = SMC_FN(init)(&params, &probe);
        if (st != SMC_OK) {
            fprintf(stderr, "smc_sim: error: parameters rejected: %s\n", smc_status_str(st));
            return 3;
        }
    }
    out = out_path ? fopen(out_path, "w") : stdout;
    if (!out) {
        fprintf(stderr, "smc_sim: error: cannot open %s: %s\n", out_path, strerror(errno));
        return 2;
    }
    fprintf(out, "t");
    for (i = 1; i <= NQ; ++i) fprintf(out, ",q%d", i);
    for (i = 1; i <= NQ; ++i) fprintf(out, ",dq%d", i);
    for (i = 1; i <= NQ; ++i) fprintf(out, ",tau%d", i);
    for (i = 1; i <= NQ; ++i) fprintf(out, ",tausw%d", i);
    for (i = 1; i <= NQ; ++i) fprintf(out, ",s%d", i);
    fputc('\n', out);

    steps = lround(T / dt);
    for (k = 0; k <= steps; ++k) {
        double t = t0 + (double)k * dt;
        sim_input_t in;
        sim_output_t o;
        sim_state_t x0 = x;
        int j;
        for (j = 0; j < 3; ++j) {
            reference_at(&cs, t + 0.5 * dt * (double)j, &in.ref[j], in.d[j]);
        }
        /* The last row reports the outputs at the final state; its step is discarded. */
        st = SMC_FN(sim_step)(&params, &plant, &in, (smc_real)dt, &x, &o);
        if (st != SMC_OK) {
            fprintf(stderr, "smc_sim: error: sim_step failed at t = %.17g: %s\n", t, smc_status_str(st));
            if (out_path) fclose(out);
            return 3;
        }
        write_row(out, t, &x0, &o);
    }
    if (out_path && fclose(out) != 0) {
        fprintf(stderr, "smc_sim: error: cannot write %s\n", out_path);
        return 2;
    }
    return 0;
}
