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
 *   --nominal l..,m..,lc..,I..,g,gx,lcy..,offset..,sense..,fv..,fc..,armature..   (the
 *             smcN_chain layout, 10n+2 values)   --actual (same layout)
 *   --kp --kv --w --tau-max --c --phi --z-max
 *   --law dsmc|smc-sgn|smc-sat|smc-tanh|ct|sta   --switching lyapunov|paper-literal|step3
 *             (sta: k1 in --kv, k2 in --w, k3 in --kp)
 *   --freeze 0|1 (hold z while a joint saturates)
 *   --law adaptive: the Slotine-Li law of smcN_adaptive_* (--c, --phi, --tau-max as above, --k,
 *             --ks (n values), --gamma, --theta-lo, --theta-hi, --theta0 (NTHETA_BASE values));
 *             RK4 on [q, q', theta] with theta' = -gamma Y^T s (a rate into a bound that is
 *             reached zeroed, theta clipped to its box after each step), tau at each stage from
 *             smcN_adaptive_step and Y from smcN_regressor2; tau_sw is -k s - ks sat(s / phi).
 *   --dt S --T S --t0 S            --q0 --qd0
 *   --ref-c --ref-a --ref-omega X  --dist --dist-omega X  --dist-step --t-step X
 *   --out FILE (default: stdout)   --format csv|f64 (default csv; f64: the same rows as binary
 *             doubles, 1 + 5n a row in the machine's byte order, no header; needs --out, not
 *             with --batch)
 *
 * Sampled mode (--sample-period TS > 0): the controller step API at a sample rate with
 * zero-order hold, noisy quantised measurements and a filtered-difference acceleration
 * (--noise-q, --noise-qd, --quant-q, --quant-qd, --filter-hz, --substeps, --seed); the CSV
 * has one row per sample with the true q, q' and the controller's tau, tau_sw, S.
 *
 * Batch mode (--batch FILE, or - for stdin): one run per line, each line holding the plant
 * (10n+2 values, as --actual), the disturbance amplitude (n), its frequency (1), a disturbance step (n) and
 * its time (1); every other setting from the command line.  Instead of CSV rows it prints one
 * line per run: status, then per joint the steady-state max |e|, max |e'| (--ss-window, default
 * 5,10), the settling time into +/- --band (0.005) and into --band-pct (5) % of |e(t0)|, max
 * |tau|, max |S| (--s-window, default 3,10) and the total variation of tau per second.
 * Exit status: 0 ok, 2 bad arguments, 3 the library reported an error (message on stderr).
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "smc_n.h"

#define NQ SMC_N
#define NPAR (10 * NQ + 2) /* the smcN_chain fields, in order (set_chain) */

typedef SMC_FN(params) params_t;
typedef SMC_FN(chain) chain_t;
/* set_chain reads the layout of derive.model.chain.PARAM_LAYOUT; the library must agree */
typedef char npar_matches_layout[(NPAR == SMC_MACRO(NCHAIN)) ? 1 : -1];
typedef SMC_FN(sim_state) sim_state_t;
typedef SMC_FN(sim_input) sim_input_t;
typedef SMC_FN(sim_output) sim_output_t;
typedef SMC_FN(adaptive_params) aparams_t;
#define NTH SMC_MACRO(NTHETA_BASE)

static int parse_list(const char *opt, const char *text, double *out, int n)
{
    int k = 0;
    const char *p = text;
    while (k < n) {
        char *end;
        errno = 0;
        out[k] = strtod(p, &end);
        if (end == p || (errno == ERANGE && !isfinite(out[k]))) {  /* underflow to subnormal is fine */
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
        c->lcy[i] = (smc_real)v[4 * NQ + 2 + i];
        c->offset[i] = (smc_real)v[5 * NQ + 2 + i];
        c->sense[i] = (smc_real)v[6 * NQ + 2 + i];
        c->fv[i] = (smc_real)v[7 * NQ + 2 + i];
        c->fc[i] = (smc_real)v[8 * NQ + 2 + i];
        c->armature[i] = (smc_real)v[9 * NQ + 2 + i];
    }
    c->g = (smc_real)v[4 * NQ];
    c->gx = (smc_real)v[4 * NQ + 1];
}

typedef struct {
    double c[NQ], a[NQ], omega, D[NQ], omega_d, step[NQ], t_step;
} case_t;

static void reference_at(const case_t *cs, double t, SMC_FN(reference) *r, smc_real d[NQ])
{
    int i;
    double sw = sin(cs->omega * t), cw = cos(cs->omega * t), sd = sin(cs->omega_d * t);
    for (i = 0; i < NQ; ++i) {
        double di = cs->D[i] * sd;
        r->q[i] = (smc_real)(cs->c[i] + cs->a[i] * sw);
        r->qd[i] = (smc_real)(cs->a[i] * cs->omega * cw);
        r->qdd[i] = (smc_real)(-cs->a[i] * cs->omega * cs->omega * sw);
        if (t >= cs->t_step) {
            di = di + cs->step[i];
        }
        d[i] = (smc_real)di;
    }
}

/* Where the rows go: f, as CSV text (%.17g) or, with --format f64, as the same numbers in
 * binary (1 + 5 NQ native doubles a row, no header: what smcgen reads back, without printing
 * and parsing a million numbers for a long run). */
typedef struct {
    FILE *f;
    int f64;
} sink_t;

/* One row: t, q, q', tau, tau_sw, S. */
static void put_row(const sink_t *out, double t, const smc_real *q, const smc_real *qd, const smc_real *tau,
                    const smc_real *tau_sw, const smc_real *s)
{
    double row[1 + 5 * NQ];
    int i;
    row[0] = t;
    for (i = 0; i < NQ; ++i) {
        row[1 + i] = (double)q[i];
        row[1 + NQ + i] = (double)qd[i];
        row[1 + 2 * NQ + i] = (double)tau[i];
        row[1 + 3 * NQ + i] = (double)tau_sw[i];
        row[1 + 4 * NQ + i] = (double)s[i];
    }
    if (out->f64) {
        (void)fwrite(row, sizeof row[0], sizeof row / sizeof row[0], out->f);
    } else {
        fprintf(out->f, "%.17g", row[0]);
        for (i = 1; i < 1 + 5 * NQ; ++i) fprintf(out->f, ",%.17g", row[i]);
        fputc('\n', out->f);
    }
}

/* The adaptive law's closed loop (--law adaptive): the right-hand side of [q, q', theta] at one
 * RK4 stage.  tau and s come from the library's smcN_adaptive_step (its theta set to the stage's,
 * which may lie outside the box by O(dt) as the stages of the numpy reference do; its theta_next
 * is not used), theta' = -gamma Y^T s from smcN_regressor2 with the projection's zeroing. */
static int adaptive_rhs(SMC_FN(adaptive) *a, const chain_t *nominal, const chain_t *plant,
                        const SMC_FN(reference) *r, const smc_real d[NQ], smc_real dt, const smc_real q[NQ],
                        const smc_real qd[NQ], const smc_real th[NTH], smc_real qdd[NQ], smc_real thd[NTH],
                        smc_real tau[NQ], smc_real s[NQ])
{
    SMC_FN(input) in;
    smc_real Y[NQ * NTH], qr_d[NQ], qr_dd[NQ], f[NQ];
    int i, j, st;
    for (i = 0; i < NQ; ++i) {
        in.q[i] = q[i];
        in.qd[i] = qd[i];
        in.qdd[i] = (smc_real)0.0;
        in.q_ref[i] = r->q[i];
        in.qd_ref[i] = r->qd[i];
        in.qdd_ref[i] = r->qdd[i];
    }
    memcpy(a->theta, th, sizeof(a->theta));
    st = SMC_FN(adaptive_step)(a, &in, dt, tau);
    if (st != SMC_OK) return st;
    for (i = 0; i < NQ; ++i) {
        smc_real e = q[i] - r->q[i], ed = qd[i] - r->qd[i];
        s[i] = a->s[i];
        qr_d[i] = r->qd[i] - a->ap.c[i] * e;
        qr_dd[i] = r->qdd[i] - a->ap.c[i] * ed;
        f[i] = tau[i] + d[i];
    }
    st = SMC_FN(regressor2)(nominal, q, qd, qr_d, qr_dd, Y);
    if (st != SMC_OK) return st;
    st = SMC_FN(forward_dynamics)(plant, q, qd, f, qdd);
    if (st != SMC_OK) return st;
    for (j = 0; j < NTH; ++j) {
        smc_real g = (smc_real)0.0;
        for (i = 0; i < NQ; ++i) g += Y[i * NTH + j] * s[i];
        thd[j] = -a->ap.gamma[j] * g;
        if ((th[j] <= a->ap.lo[j] && thd[j] < (smc_real)0.0) || (th[j] >= a->ap.hi[j] && thd[j] > (smc_real)0.0)) {
            thd[j] = (smc_real)0.0;
        }
    }
    return SMC_OK;
}

/* The feedback part of the adaptive law's torque, reported as tau_sw: -k s - ks sat(s / phi). */
static void adaptive_tau_sw(const aparams_t *ap, const smc_real s[NQ], smc_real out[NQ])
{
    int i;
    for (i = 0; i < NQ; ++i) {
        smc_real u = s[i] / ap->phi[i];
        u = u > (smc_real)1.0 ? (smc_real)1.0 : (u < (smc_real)-1.0 ? (smc_real)-1.0 : u);
        out[i] = -ap->k[i] * s[i] - ap->ks[i] * u;
    }
}

/* One RK4 step of the adaptive closed loop (the stages at in->ref[0], [1], [1], [2]); x->z is
 * not used, th is the estimate.  out gets tau, tau_sw, s of the first stage. */
static int adaptive_sim_step(SMC_FN(adaptive) *a, const chain_t *nominal, const chain_t *plant,
                             const sim_input_t *in, smc_real dt, sim_state_t *x, smc_real th[NTH], sim_output_t *o)
{
    smc_real kq[4][NQ], kv[4][NQ], kt[4][NTH], qs[NQ], vs[NQ], ts[NTH], tau[NQ], s[NQ];
    const smc_real h[4] = {(smc_real)0.0, (smc_real)0.5, (smc_real)0.5, (smc_real)1.0};
    const int ref[4] = {0, 1, 1, 2};
    int j, i, st;
    for (j = 0; j < 4; ++j) {
        for (i = 0; i < NQ; ++i) {
            qs[i] = j == 0 ? x->q[i] : x->q[i] + h[j] * dt * kq[j - 1][i];
            vs[i] = j == 0 ? x->qd[i] : x->qd[i] + h[j] * dt * kv[j - 1][i];
            kq[j][i] = vs[i];
        }
        for (i = 0; i < NTH; ++i) ts[i] = j == 0 ? th[i] : th[i] + h[j] * dt * kt[j - 1][i];
        st = adaptive_rhs(a, nominal, plant, &in->ref[ref[j]], in->d[ref[j]], dt, qs, vs, ts, kv[j], kt[j], tau, s);
        if (st != SMC_OK) return st;
        if (j == 0) {
            memcpy(o->tau, tau, sizeof(o->tau));
            memcpy(o->s, s, sizeof(o->s));
            adaptive_tau_sw(&a->ap, s, o->tau_sw);
        }
    }
    for (i = 0; i < NQ; ++i) {
        x->q[i] = x->q[i] + dt / (smc_real)6.0 * (kq[0][i] + (smc_real)2.0 * kq[1][i] + (smc_real)2.0 * kq[2][i] + kq[3][i]);
        x->qd[i] = x->qd[i] + dt / (smc_real)6.0 * (kv[0][i] + (smc_real)2.0 * kv[1][i] + (smc_real)2.0 * kv[2][i] + kv[3][i]);
    }
    for (i = 0; i < NTH; ++i) {
        smc_real v = th[i] + dt / (smc_real)6.0 * (kt[0][i] + (smc_real)2.0 * kt[1][i] + (smc_real)2.0 * kt[2][i] + kt[3][i]);
        th[i] = v < a->ap.lo[i] ? a->ap.lo[i] : (v > a->ap.hi[i] ? a->ap.hi[i] : v);
    }
    return SMC_OK;
}

/* Summary of one run (batch mode), with the definitions of derive/sim/metrics.py:
 * steady-state windows are closed intervals with a 1e-6 dt tolerance; settling time is
 * t[last sample outside the band + 1] - t0 (0 if never outside, inf if the last is outside). */
typedef struct {
    double ss_from, ss_to, s_from, s_to, band, band_pct;
} windows_t;

typedef struct {
    double ss_e[NQ], ss_ed[NQ], settle_abs[NQ], settle_pct[NQ], max_tau[NQ], max_s[NQ], tv_tau[NQ];
} metrics_t;

typedef struct {
    long last_out_abs[NQ], last_out_pct[NQ];
    double band_pct[NQ], prev_tau[NQ];
} track_t;

static void track_row(const windows_t *wn, const case_t *cs, long k, long steps, double t, double dt,
                      const sim_state_t *x, const sim_output_t *o, metrics_t *m, track_t *tr)
{
    int i;
    double tol = 1e-6 * dt;
    double sw = sin(cs->omega * t), cw = cos(cs->omega * t);
    for (i = 0; i < NQ; ++i) {
        double e = (double)x->q[i] - (cs->c[i] + cs->a[i] * sw);
        double ed = (double)x->qd[i] - cs->a[i] * cs->omega * cw;
        double tau = (double)o->tau[i], s = (double)o->s[i];
        if (k == 0) {
            tr->band_pct[i] = wn->band_pct / 100.0 * fabs(e);
            tr->last_out_abs[i] = tr->last_out_pct[i] = -1;
            m->ss_e[i] = m->ss_ed[i] = m->max_tau[i] = m->max_s[i] = m->tv_tau[i] = 0.0;
        } else {
            m->tv_tau[i] += fabs(tau - tr->prev_tau[i]);
        }
        tr->prev_tau[i] = tau;
        if (!(fabs(e) <= wn->band)) tr->last_out_abs[i] = k;
        if (!(fabs(e) <= tr->band_pct[i])) tr->last_out_pct[i] = k;
        if (t >= wn->ss_from - tol && t <= wn->ss_to + tol) {
            if (fabs(e) > m->ss_e[i]) m->ss_e[i] = fabs(e);
            if (fabs(ed) > m->ss_ed[i]) m->ss_ed[i] = fabs(ed);
        }
        if (t >= wn->s_from - tol && t <= wn->s_to + tol && fabs(s) > m->max_s[i]) m->max_s[i] = fabs(s);
        if (fabs(tau) > m->max_tau[i]) m->max_tau[i] = fabs(tau);
        if (k == steps) {
            m->settle_abs[i] = tr->last_out_abs[i] < 0 ? 0.0 : tr->last_out_abs[i] == steps ? HUGE_VAL
                               : (double)(tr->last_out_abs[i] + 1) * dt;
            m->settle_pct[i] = tr->last_out_pct[i] < 0 ? 0.0 : tr->last_out_pct[i] == steps ? HUGE_VAL
                               : (double)(tr->last_out_pct[i] + 1) * dt;
            if (steps > 0) m->tv_tau[i] /= (double)steps * dt;
        }
    }
}

static void put_metric(FILE *f, int st, const double v[NQ])
{
    int i;
    for (i = 0; i < NQ; ++i) {
        if (st) {
            fputs(",nan", f);
        } else {
            fprintf(f, ",%.17g", v[i]);
        }
    }
}

/* Run the closed loop from x; writes CSV rows to csv (if not NULL), the summary to m (if not
 * NULL).  Returns SMC_OK or the first error status (t_fail set). */
static int run(const params_t *params, const aparams_t *ap, const chain_t *plant, const case_t *cs, sim_state_t x,
               double dt, double T, double t0, const sink_t *csv, const windows_t *wn, metrics_t *m, double *t_fail)
{
    long k, steps = lround(T / dt);
    track_t tr;
    SMC_FN(adaptive) ad;
    smc_real th[NTH] = { SMC_LIT(0.0) };  /* set from theta0 when ap; zeroed for the compiler's flow analysis */
    if (ap) {  /* the adaptive law (--law adaptive): its object, theta from theta0 */
        int st = SMC_FN(adaptive_setup)(&ad, &params->model, ap);
        if (st != SMC_OK) {
            *t_fail = t0;
            return st;
        }
        memcpy(th, ap->theta0, sizeof(th));
    }
    for (k = 0; k <= steps; ++k) {
        double t = t0 + (double)k * dt;
        sim_input_t in;
        sim_output_t o;
        sim_state_t x0 = x;
        int j, st;
        for (j = 0; j < 3; ++j) {
            reference_at(cs, t + 0.5 * dt * (double)j, &in.ref[j], in.d[j]);
        }
        /* The last row reports the outputs at the final state; its step is discarded. */
        st = ap ? adaptive_sim_step(&ad, &params->model, plant, &in, (smc_real)dt, &x, th, &o)
                : SMC_FN(sim_step)(params, plant, &in, (smc_real)dt, &x, &o);
        if (st != SMC_OK) {
            *t_fail = t;
            return st;
        }
        if (csv) put_row(csv, t, x0.q, x0.qd, o.tau, o.tau_sw, o.s);
        if (m) track_row(wn, cs, k, steps, t, dt, &x0, &o, m, &tr);
    }
    return SMC_OK;
}



/* Sampled-controller mode: the firmware's view.  The plant is integrated by RK4 with
 * `substeps` steps per sample and the torque held (zero-order hold); at each sample the
 * controller step (smcN_step) sees q and q' with Gaussian noise and quantisation, and an
 * acceleration from the difference of the measured velocity through a first-order low-pass
 * filter (cutoff filter_hz; 0 = unfiltered).  Noise from a seeded xorshift64* generator. */
typedef struct {
    double period, noise_q, noise_qd, quant_q, quant_qd, filter_hz;
    int substeps;
    unsigned long long seed;
} sampled_t;

static double rng_uniform(unsigned long long *s)
{
    unsigned long long x = *s;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    *s = x;
    return ((double)((x * 2685821657736338717ULL) >> 11) + 0.5) / 9007199254740992.0;
}

static double rng_gauss(unsigned long long *s)
{
    double u1 = rng_uniform(s), u2 = rng_uniform(s);
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

static double quantise(double x, double step)
{
    return step > 0.0 ? step * floor(x / step + 0.5) : x;
}

static int plant_rhs(const chain_t *plant, const smc_real q[NQ], const smc_real qd[NQ], const smc_real tau[NQ],
                     smc_real qdd[NQ])
{
    return SMC_FN(forward_dynamics)(plant, q, qd, tau, qdd);
}

static int plant_rk4(const chain_t *plant, smc_real q[NQ], smc_real qd[NQ], const smc_real tau_c[NQ],
                     const case_t *cs, double t, double h)
{
    smc_real kq[4][NQ], kv[4][NQ], qs[NQ], vs[NQ], tau[NQ];
    SMC_FN(reference) r;
    smc_real d[NQ];
    const double c[4] = {0.0, 0.5, 0.5, 1.0};
    int st, j, i;
    for (j = 0; j < 4; ++j) {
        for (i = 0; i < NQ; ++i) {
            qs[i] = j == 0 ? q[i] : (smc_real)((double)q[i] + c[j] * h * (double)kq[j - 1][i]);
            vs[i] = j == 0 ? qd[i] : (smc_real)((double)qd[i] + c[j] * h * (double)kv[j - 1][i]);
        }
        reference_at(cs, t + c[j] * h, &r, d);
        for (i = 0; i < NQ; ++i) {
            tau[i] = tau_c[i] + d[i];
            kq[j][i] = vs[i];
        }
        st = plant_rhs(plant, qs, vs, tau, kv[j]);
        if (st != SMC_OK) return st;
    }
    for (i = 0; i < NQ; ++i) {
        q[i] = (smc_real)((double)q[i] + h / 6.0 * ((double)kq[0][i] + 2.0 * (double)kq[1][i] + 2.0 * (double)kq[2][i] +
                                                    (double)kq[3][i]));
        qd[i] = (smc_real)((double)qd[i] + h / 6.0 * ((double)kv[0][i] + 2.0 * (double)kv[1][i] +
                                                      2.0 * (double)kv[2][i] + (double)kv[3][i]));
    }
    return SMC_OK;
}

static int run_sampled(const params_t *params, const aparams_t *ap, const chain_t *plant, const case_t *cs,
                       const sim_state_t *x0, double T, double t0, const sampled_t *sm, const sink_t *csv, double *t_fail)
{
    SMC_FN(ctrl) state;
    SMC_FN(adaptive) ad;
    smc_real tsw[NQ];
    SMC_FN(input) in;
    smc_real q[NQ], qd[NQ], tau[NQ];
    double qd_prev[NQ], acc[NQ];
    unsigned long long rs = sm->seed ? sm->seed : 88172645463325252ULL;
    long k, steps = lround(T / sm->period);
    double h = sm->period / (double)sm->substeps;
    double a = sm->filter_hz > 0.0 ? 1.0 - exp(-6.283185307179586 * sm->filter_hz * sm->period) : 1.0;
    int i, st = ap ? SMC_FN(adaptive_setup)(&ad, &params->model, ap) : SMC_FN(setup)(&state, params);
    if (st != SMC_OK) {
        *t_fail = t0;
        return st;
    }
    for (i = 0; i < NQ; ++i) {
        q[i] = x0->q[i];
        qd[i] = x0->qd[i];
        acc[i] = 0.0;
    }
    for (k = 0; k <= steps; ++k) {
        double t = t0 + (double)k * sm->period;
        SMC_FN(reference) r;
        smc_real d[NQ];
        int m;
        reference_at(cs, t, &r, d);
        for (i = 0; i < NQ; ++i) {
            double qm = quantise((double)q[i] + sm->noise_q * rng_gauss(&rs), sm->quant_q);
            double vm = quantise((double)qd[i] + sm->noise_qd * rng_gauss(&rs), sm->quant_qd);
            if (k > 0) {
                acc[i] += a * ((vm - qd_prev[i]) / sm->period - acc[i]);
            }
            qd_prev[i] = vm;
            in.q[i] = (smc_real)qm;
            in.qd[i] = (smc_real)vm;
            in.qdd[i] = (smc_real)acc[i];
            in.q_ref[i] = r.q[i];
            in.qd_ref[i] = r.qd[i];
            in.qdd_ref[i] = r.qdd[i];
        }
        st = ap ? SMC_FN(adaptive_step)(&ad, &in, (smc_real)sm->period, tau)
                : SMC_FN(step)(&state, &in, (smc_real)sm->period, tau);
        if (st != SMC_OK) {
            *t_fail = t;
            return st;
        }
        if (ap) {
            adaptive_tau_sw(&ad.ap, ad.s, tsw);
        }
        if (csv) put_row(csv, t, q, qd, tau, ap ? tsw : state.tau_sw, ap ? ad.s : state.s);
        if (k == steps) break;
        for (m = 0; m < sm->substeps; ++m) {
            st = plant_rk4(plant, q, qd, tau, cs, t + (double)m * h, h);
            if (st != SMC_OK) {
                *t_fail = t + (double)m * h;
                return st;
            }
        }
    }
    return SMC_OK;
}

int main(int argc, char **argv)
{
    params_t params;
    aparams_t ap;
    int adaptive = 0;
    chain_t plant;
    case_t cs;
    sim_state_t x;
    double v[NPAR], tmp[NQ];
    double dt = 1e-3, T = 10.0, t0 = 0.0, one;
    const char *out_path = NULL, *batch_path = NULL;
    sink_t sink = {NULL, 0};
    FILE *out;
    windows_t wn = {5.0, 10.0, 3.0, 10.0, 0.005, 5.0};
    sampled_t sm = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 10, 0ULL};
    double sv;
    double win[2];
    int i, st, have_nominal = 0, have_actual = 0;

    memset(&params, 0, sizeof(params));
    memset(&ap, 0, sizeof(ap));
    memset(&plant, 0, sizeof(plant));
    memset(&x, 0, sizeof(x));
    for (i = 0; i < NQ; ++i) {
        cs.c[i] = 1.0;
        cs.a[i] = (i % 2 == 0) ? 0.2 : -0.2;
        cs.D[i] = 0.5;
        cs.step[i] = 0.0;
        params.kp[i] = (smc_real)4.0;
        params.kv[i] = (smc_real)4.0;
        params.w[i] = (smc_real)1.0;
        params.c[i] = (smc_real)2.0;
        params.phi[i] = (smc_real)0.05;
    }
    cs.omega = 3.14159265358979323846;
    cs.omega_d = cs.omega;
    cs.t_step = HUGE_VAL;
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
            if (!parse_list(opt, val, v, NPAR)) return 2;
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
        } else if (!strcmp(opt, "--k") || !strcmp(opt, "--ks")) {
            int j;
            if (!parse_list(opt, val, tmp, NQ)) return 2;
            for (j = 0; j < NQ; ++j) {
                if (opt[3] == 's') ap.ks[j] = (smc_real)tmp[j];
                else ap.k[j] = (smc_real)tmp[j];
            }
        } else if (!strcmp(opt, "--gamma") || !strcmp(opt, "--theta-lo") || !strcmp(opt, "--theta-hi") ||
                   !strcmp(opt, "--theta0")) {
            double tt[NTH];
            int j;
            if (!parse_list(opt, val, tt, NTH)) return 2;
            for (j = 0; j < NTH; ++j) {
                smc_real r = (smc_real)tt[j];
                if (!strcmp(opt, "--gamma")) ap.gamma[j] = r;
                else if (!strcmp(opt, "--theta-lo")) ap.lo[j] = r;
                else if (!strcmp(opt, "--theta-hi")) ap.hi[j] = r;
                else ap.theta0[j] = r;
            }
        } else if (!strcmp(opt, "--ref-c")) {
            if (!parse_list(opt, val, cs.c, NQ)) return 2;
        } else if (!strcmp(opt, "--ref-a")) {
            if (!parse_list(opt, val, cs.a, NQ)) return 2;
        } else if (!strcmp(opt, "--dist")) {
            if (!parse_list(opt, val, cs.D, NQ)) return 2;
        } else if (!strcmp(opt, "--dist-step")) {
            if (!parse_list(opt, val, cs.step, NQ)) return 2;
        } else if (!strcmp(opt, "--t-step")) {
            if (!parse_list(opt, val, &cs.t_step, 1)) return 2;
        } else if (!strcmp(opt, "--ss-window") || !strcmp(opt, "--s-window")) {
            if (!parse_list(opt, val, win, 2)) return 2;
            if (opt[2] == 's' && opt[3] == 's') {
                wn.ss_from = win[0];
                wn.ss_to = win[1];
            } else {
                wn.s_from = win[0];
                wn.s_to = win[1];
            }
        } else if (!strcmp(opt, "--band")) {
            if (!parse_list(opt, val, &wn.band, 1)) return 2;
        } else if (!strcmp(opt, "--band-pct")) {
            if (!parse_list(opt, val, &wn.band_pct, 1)) return 2;
        } else if (!strcmp(opt, "--sample-period") || !strcmp(opt, "--noise-q") || !strcmp(opt, "--noise-qd") ||
                   !strcmp(opt, "--quant-q") || !strcmp(opt, "--quant-qd") || !strcmp(opt, "--filter-hz") ||
                   !strcmp(opt, "--substeps") || !strcmp(opt, "--seed")) {
            if (!parse_list(opt, val, &sv, 1)) return 2;
            if (!isfinite(sv) || sv < 0.0) {
                fprintf(stderr, "smc_sim: error: %s must be a finite number >= 0\n", opt);
                return 2;
            }
            if (!strcmp(opt, "--sample-period")) sm.period = sv;
            else if (!strcmp(opt, "--noise-q")) sm.noise_q = sv;
            else if (!strcmp(opt, "--noise-qd")) sm.noise_qd = sv;
            else if (!strcmp(opt, "--quant-q")) sm.quant_q = sv;
            else if (!strcmp(opt, "--quant-qd")) sm.quant_qd = sv;
            else if (!strcmp(opt, "--filter-hz")) sm.filter_hz = sv;
            else if (!strcmp(opt, "--substeps")) sm.substeps = (int)sv;
            else sm.seed = (unsigned long long)sv;
            if (sm.substeps < 1) {
                fprintf(stderr, "smc_sim: error: --substeps must be >= 1\n");
                return 2;
            }
        } else if (!strcmp(opt, "--batch")) {
            batch_path = val;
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
        } else if (!strcmp(opt, "--law") && !strcmp(val, "adaptive")) {
            adaptive = 1;
        } else if (!strcmp(opt, "--law")) {
            int l;
            adaptive = 0;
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
        } else if (!strcmp(opt, "--format")) {
            if (strcmp(val, "csv") && strcmp(val, "f64")) {
                fprintf(stderr, "smc_sim: error: --format takes csv or f64\n");
                return 2;
            }
            sink.f64 = val[0] == 'f';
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
    if (adaptive) {  /* the shared options: --c, --phi, --tau-max */
        memcpy(ap.c, params.c, sizeof(ap.c));
        memcpy(ap.phi, params.phi, sizeof(ap.phi));
        memcpy(ap.tau_max, params.tau_max, sizeof(ap.tau_max));
    }
    {
        SMC_FN(ctrl) probe;
        SMC_FN(adaptive) aprobe;
        st = adaptive ? SMC_FN(adaptive_setup)(&aprobe, &params.model, &ap) : SMC_FN(setup)(&probe, &params);
        if (st != SMC_OK) {
            fprintf(stderr, "smc_sim: error: parameters rejected: %s\n", smc_status_str(st));
            return 3;
        }
    }
    if (sink.f64 && (!out_path || batch_path)) {
        fprintf(stderr, "smc_sim: error: --format f64 needs --out FILE and no --batch\n");
        return 2;
    }
    out = out_path ? fopen(out_path, sink.f64 ? "wb" : "w") : stdout;
    sink.f = out;
    if (!out) {
        fprintf(stderr, "smc_sim: error: cannot open %s: %s\n", out_path, strerror(errno));
        return 2;
    }
    if (batch_path) {
        FILE *bf = strcmp(batch_path, "-") ? fopen(batch_path, "r") : stdin;
        char line[8192];
        long lineno = 0;
        if (!bf) {
            fprintf(stderr, "smc_sim: error: cannot open %s: %s\n", batch_path, strerror(errno));
            return 2;
        }
        while (fgets(line, sizeof line, bf)) {
            double vals[NPAR + NQ + 1 + NQ + 1];
            const int nv = (int)(sizeof vals / sizeof vals[0]);
            char *nl = strchr(line, '\n');
            case_t c2 = cs;
            chain_t pl;
            metrics_t mt;
            double tf = 0.0;
            ++lineno;
            if (nl) *nl = '\0';
            if (line[0] == '\0') continue;
            if (!parse_list("--batch line", line, vals, nv)) {
                fprintf(stderr, "smc_sim: error: batch line %ld needs %d numbers\n", lineno, nv);
                return 2;
            }
            set_chain(&pl, vals);
            for (i = 0; i < NQ; ++i) {
                c2.D[i] = vals[NPAR + i];
                c2.step[i] = vals[NPAR + 1 + NQ + i];
            }
            c2.omega_d = vals[NPAR + NQ];
            c2.t_step = vals[nv - 1];
            st = run(&params, adaptive ? &ap : NULL, &pl, &c2, x, dt, T, t0, NULL, &wn, &mt, &tf);
            fprintf(out, "%d", st);
            put_metric(out, st, mt.ss_e);
            put_metric(out, st, mt.ss_ed);
            put_metric(out, st, mt.settle_abs);
            put_metric(out, st, mt.settle_pct);
            put_metric(out, st, mt.max_tau);
            put_metric(out, st, mt.max_s);
            put_metric(out, st, mt.tv_tau);
            fputc('\n', out);
            fflush(out);
        }
        if (bf != stdin) fclose(bf);
    } else {
        double tf = 0.0;
        if (!sink.f64) {
            fprintf(out, "t");
            for (i = 1; i <= NQ; ++i) fprintf(out, ",q%d", i);
            for (i = 1; i <= NQ; ++i) fprintf(out, ",dq%d", i);
            for (i = 1; i <= NQ; ++i) fprintf(out, ",tau%d", i);
            for (i = 1; i <= NQ; ++i) fprintf(out, ",tausw%d", i);
            for (i = 1; i <= NQ; ++i) fprintf(out, ",s%d", i);
            fputc('\n', out);
        }
        if (sm.period > 0.0) {
            st = run_sampled(&params, adaptive ? &ap : NULL, &plant, &cs, &x, T, t0, &sm, &sink, &tf);
        } else {
            st = run(&params, adaptive ? &ap : NULL, &plant, &cs, x, dt, T, t0, &sink, NULL, NULL, &tf);
        }
        if (st != SMC_OK) {
            fprintf(stderr, "smc_sim: error: sim_step failed at t = %.17g: %s\n", tf, smc_status_str(st));
            if (out_path) fclose(out);
            return 3;
        }
    }
    if (out_path && ((ferror(out) != 0) | (fclose(out) != 0))) {
        fprintf(stderr, "smc_sim: error: cannot write %s\n", out_path);
        return 2;
    }
    return 0;
}
