/* bench_main.c -- timing harness for benchmarks/bench_c.py (one executable per n).
 *
 * Build (bench_c.py does this; same flags for every translation unit, no LTO, so nothing is
 * inlined across the generated / hand-written boundary):
 *   gcc -O2 -std=c99 -DNQ=6 -DSMC_H='"smc6.h"' -DSMC_KH='"smc6_kernels.h"' -I<gen>/n6 \
 *       -DSMC_N=6 -DHAND_RNEA -I<dir of bench_args.h> -Iruntime_c -Itools/cortexm/c bench_main.c \
 *       tools/cortexm/c/{hand_rnea.c,hand_ctrl.c[,hand_ctrl2.c]} <gen>/n6/{smc6.c,smc6_kernels.c,smc_runtime.c} -lm
 * Run:    ./bench [batches] [rounds] [chunk_us] [seed]        (defaults 15 21 300)
 *
 * 1. A table of K random states (angles, rates, accelerations, references, switching state,
 *    link parameters, gains, torque limits -- half of them finite so the clamp is exercised)
 *    is built from a fixed seed; every timed call takes the next entry, so nothing can be
 *    constant-folded, and outputs are accumulated into a volatile sink.
 * 2. Checks, before any timing, on the tables of CHECK_SEEDS seeds (seed, seed + 1, ...):
 *    hand-written vs generated outputs on every entry (max abs and relative difference,
 *    relative = max abs / max |generated| per output): the kernels against hand_rnea.c and
 *    (n = 2) hand_ctrl2.c, the API smcN_step against the hand-written RNEA controller
 *    (tools/cortexm/c/hand_ctrl.c: setup + checked step, set up from the same smcN_params,
 *    fed the same smcN_input), and the API against its kernel.  Exit status 3 if any relative
 *    difference exceeds 1e-9, or a step or setup fails on one side only.
 * 3. Timing: each variant is calibrated to a chunk of about chunk_us of calls (the
 *    calibration and >= 20 ms at full length are the warm-up).  A batch is `rounds` rounds;
 *    a round runs one chunk of every variant, one after the other, in an order rotated every
 *    round, so compared variants run microseconds apart and see the same machine state (on
 *    a shared, loaded machine a preempted or slowed chunk hits one round, not one variant).
 *    Each chunk gives ns per call from clock_gettime(CLOCK_MONOTONIC).
 * Output: one JSON object on stdout with every chunk's ns per call; bench_c.py takes, per
 * batch, the median over rounds (and the median of the per-round paired ratios), then the
 * median over batches. */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include SMC_H
#include SMC_KH
#include "hand.h"
#include "hand_ctrl.h"

#ifndef NQ
#error "compile with -DNQ=<number of links>"
#endif

#define PASTE3_(a, b, c) a##b##c
#define PASTE3(a, b, c) PASTE3_(a, b, c)
#define SMC(name) PASTE3(smc, NQ, name)      /* SMC(_step) -> smc6_step */
#define SMC_UPPER(name) PASTE3(SMC, NQ, name) /* SMC_UPPER(_NQ) -> SMC6_NQ */
#define NPF SMC_UPPER(_NCHAIN)                 /* PARAM_LAYOUT: l, m, lc, I, g, gx, lcy, offset, sense, fv, fc, armature */
#define NP SMC_UPPER(_NP)                      /* the kernels' p: the rows not folded (BENCH_P_KEPT) */
#define K 32                                  /* table entries (power of two) */
#define TOL_REL 1e-9
#define CHECK_SEEDS 4                         /* tables checked before timing */

#define WLEN(sz) ((sz) > 0 ? (sz) : 1)
/* bench_args.h, written by bench_c.py from the kernels' casadi.Function signatures:
 * STEP_K / ID_K (kernel names), STEP_SZ_* / ID_SZ_* (their work sizes), and
 * STEP_FILL_ARGS(a, e), ID_FILL_ARGS(a, e), STEP_FILL_RES(r, o) (the step's one output, written
 * into o of STEP_OUT_LEN from its second block), STEP_PROTECT(o, e) (the protections of
 * smcN_step, smc_protect, after the kernel: then o holds tau, z_next, s, tau_sw at STEP_OFF_*),
 * ID_FILL_RES(r, tau): the kernels' arguments by name, in the kernels' order. */
#include "bench_args.h"

typedef struct {
    double q[NQ], qd[NQ], qdd[NQ], ref[3 * NQ], z[NQ], dt, p[NPF], pk[NP];
    double in[6 * NQ];                          /* q, qd, qdd, ref: the step kernel's input in */
    double kp[NQ], kv[NQ], w[NQ], tau_max[NQ], v[NQ];
    double c[NQ], phi[NQ], z_max[NQ], freeze;   /* inputs of other laws / protections: off */
#ifdef BENCH_BLK_LEN
    double blk[BENCH_BLK_LEN];                  /* the step kernel's packed parameters (pk) */
#endif
#ifdef BENCH_DBLK_LEN
    double dblk[BENCH_DBLK_LEN];                /* what the step kernel uses of them (dk, its derive kernel) */
#endif
} entry;

static entry tab[K];
static const double *step_arg[K][WLEN(STEP_SZ_ARG)];
static const double *id_arg[K][WLEN(ID_SZ_ARG)];
static SMC(_params) api_params[K];
static SMC(_ctrl) api_state[K];
static SMC(_input) api_input[K];
static hand_ctrl hand_state[K];
static volatile double sink;
/* output buffer for kernel outputs the benchmark does not read (every kernel output is an
 * NQ-vector; the kernels no longer accept NULL outputs) */
static double spare[NQ];

/* ---------------------------------------------------------------- random table */
static unsigned long long rng_state = 0x9E3779B97F4A7C15ULL;

static double urand(double lo, double hi)
{
    /* xorshift64*: deterministic, independent of the C library's rand() */
    unsigned long long x = rng_state;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    rng_state = x;
    x *= 0x2545F4914F6CDD1DULL;
    return lo + (hi - lo) * ((double)(x >> 11) * (1.0 / 9007199254740992.0));
}

static void build_table(void)
{
    int k, i;
    for (k = 0; k < K; ++k) {
        entry *e = &tab[k];
        for (i = 0; i < NQ; ++i) {
            e->q[i] = urand(-3.14159, 3.14159);
            e->qd[i] = urand(-2.0, 2.0);
            e->qdd[i] = urand(-5.0, 5.0);
            e->ref[i] = urand(-3.14159, 3.14159);
            e->ref[NQ + i] = urand(-2.0, 2.0);
            e->ref[2 * NQ + i] = urand(-5.0, 5.0);
            e->z[i] = urand(-1.0, 1.0);
            e->v[i] = urand(-5.0, 5.0);
            e->p[i] = urand(0.3, 1.2);                 /* l */
            e->p[NQ + i] = urand(0.5, 3.0);            /* m */
            e->p[2 * NQ + i] = urand(0.1, 0.6);        /* lc */
            e->p[3 * NQ + i] = urand(0.01, 0.3);       /* I */
            e->p[4 * NQ + 2 + i] = 0.0;                /* lcy: the paper's link, as hand_* assume */
            e->p[5 * NQ + 2 + i] = 0.0;                /* offset */
            e->p[6 * NQ + 2 + i] = 1.0;                /* sense */
            e->p[7 * NQ + 2 + i] = 0.0;                /* fv, fc, armature: the rigid model, as hand_* */
            e->p[8 * NQ + 2 + i] = 0.0;
            e->p[9 * NQ + 2 + i] = 0.0;
            e->kp[i] = urand(1.0, 30.0);
            e->kv[i] = urand(1.0, 10.0);
            e->w[i] = urand(0.5, 3.0);
            /* half the entries unlimited, the others with limits that often bind */
            e->tau_max[i] = (k & 1) ? (double)INFINITY : urand(1.0, 40.0);
            e->c[i] = urand(1.0, 10.0);
            e->phi[i] = urand(0.05, 0.5);
#if HAND_Z_MAX
            /* where the library has the bound: a third of the entries bounded, often at it */
            e->z_max[i] = (k % 3 == 1) ? urand(0.05, 1.0) : (double)INFINITY;
#else
            e->z_max[i] = (double)INFINITY;        /* no anti-windup bound */
#endif
        }
#if HAND_FREEZE
        e->freeze = (k % 4 == 2) ? 1.0 : 0.0;      /* a quarter with conditional integration */
#else
        e->freeze = 0.0;                           /* no conditional integration */
#endif
        e->p[4 * NQ] = 9.81;
        e->p[4 * NQ + 1] = 0.0;                    /* gx */
#ifdef BENCH_P_FIXED
        {   /* a --specialize build: its kernels compute with the baked model, so the table uses it */
            static const double p_fixed[NPF] = BENCH_P_FIXED;
            memcpy(e->p, p_fixed, sizeof(p_fixed));
        }
#endif
        {   /* the kernels' p: the entries of the rows not folded into constants at generation */
            static const int kept[NP] = BENCH_P_KEPT;
            for (i = 0; i < NP; ++i) e->pk[i] = e->p[kept[i]];
        }
        e->dt = urand(1e-4, 1e-2);
        memcpy(e->in, e->q, sizeof(e->q));
        memcpy(e->in + NQ, e->qd, sizeof(e->qd));
        memcpy(e->in + 2 * NQ, e->qdd, sizeof(e->qdd));
        memcpy(e->in + 3 * NQ, e->ref, sizeof(e->ref));

#ifdef BENCH_FILL_BLK
        BENCH_FILL_BLK(e);                      /* after every field it packs */
#endif
#ifdef BENCH_FILL_DBLK
        BENCH_FILL_DBLK(e);                     /* once per entry, as smcN_setup does */
#endif
        for (i = 0; i < WLEN(STEP_SZ_ARG); ++i) step_arg[k][i] = 0;
        STEP_FILL_ARGS(step_arg[k], e);
        for (i = 0; i < WLEN(ID_SZ_ARG); ++i) id_arg[k][i] = 0;
        ID_FILL_ARGS(id_arg[k], e);

        {
            static const SMC(_params) defaults = SMC_UPPER(_PARAMS_DEFAULT);
            SMC(_params) *pp = &api_params[k];
            SMC(_input) *in = &api_input[k];
            *pp = defaults;                     /* then override what the table varies */
            for (i = 0; i < NQ; ++i) {
                pp->model.l[i] = e->p[i];
                pp->model.m[i] = e->p[NQ + i];
                pp->model.lc[i] = e->p[2 * NQ + i];
                pp->model.I[i] = e->p[3 * NQ + i];
                pp->kp[i] = e->kp[i];
                pp->kv[i] = e->kv[i];
                pp->w[i] = e->w[i];
                pp->tau_max[i] = isinf(e->tau_max[i]) ? 0.0 : e->tau_max[i];  /* 0: no limit */
                pp->z_max[i] = isinf(e->z_max[i]) ? 0.0 : e->z_max[i];        /* 0: no bound */
                in->q[i] = e->q[i]; in->qd[i] = e->qd[i]; in->qdd[i] = e->qdd[i];
                in->q_ref[i] = e->ref[i]; in->qd_ref[i] = e->ref[NQ + i];
                in->qdd_ref[i] = e->ref[2 * NQ + i];
            }
            pp->model.g = e->p[4 * NQ];
            pp->freeze_on_saturation = e->freeze > 0.0;
            pp->switching = SMC_SWITCHING_LYAPUNOV;
        }
    }
}

static int reset_api_states(void)
{
    int k;
    for (k = 0; k < K; ++k) {
        if (SMC(_setup)(&api_state[k], &api_params[k]) != SMC_OK) return 0;
        memcpy(api_state[k].z, tab[k].z, sizeof(tab[k].z));
        if (hand_setup(&hand_state[k], &api_params[k]) != HAND_OK) return 0;
        memcpy(hand_state[k].z, tab[k].z, sizeof(tab[k].z));
    }
    return 1;
}

static void seed_table(unsigned long long seed)
{
    rng_state = 0x9E3779B97F4A7C15ULL ^ (seed * 0xD1B54A32D192ED03ULL);
    build_table();
}

/* ---------------------------------------------------------------- checks */
typedef struct { double max_abs, max_ref; } diff;

static void diff_add(diff *d, const double *gen, const double *ref, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        double a = fabs(gen[i] - ref[i]);
        if (!(a <= d->max_abs)) d->max_abs = a;          /* NaN propagates */
        if (fabs(gen[i]) > d->max_ref) d->max_ref = fabs(gen[i]);
    }
}

static double diff_rel(const diff *d) { return d->max_ref > 0.0 ? d->max_abs / d->max_ref : d->max_abs; }

static int report(const char *name, const diff *d, int *first)
{
    double rel = diff_rel(d);
    int ok = rel <= TOL_REL;
    printf("%s\"%s\": {\"max_abs\": %.3e, \"max_gen\": %.6g, \"rel\": %.3e, \"ok\": %s}",
           *first ? "" : ", ", name, d->max_abs, d->max_ref, rel, ok ? "true" : "false");
    *first = 0;
    if (!ok) fprintf(stderr, "bench_main n=%d: CHECK FAILED %s: max abs %.3e, relative %.3e > %.0e\n",
                     NQ, name, d->max_abs, rel, TOL_REL);
    return ok;
}

static int run_checks(unsigned long long seed0)
{
    diff d_id = {0, 0}, d_api_tau = {0, 0}, d_api_z = {0, 0};
    diff r_tau = {0, 0}, r_z = {0, 0}, r_s = {0, 0}, r_sw = {0, 0};   /* smcN_step vs hand_step */
    int sd, hand_status_ok = 1;
#if NQ == 2
    diff d_tau = {0, 0}, d_zn = {0, 0}, d_s = {0, 0}, d_sw = {0, 0};
#endif
    int k, ok = 1, first = 1, api_status_ok = 1;
    int iw[WLEN(STEP_SZ_IW) + WLEN(ID_SZ_IW)];
    double wk[WLEN(STEP_SZ_W) + WLEN(ID_SZ_W)];
    for (sd = 0; sd < CHECK_SEEDS; ++sd) {
        seed_table(seed0 + (unsigned long long)sd);
        if (!reset_api_states()) {
            fprintf(stderr, "bench_main n=%d: smc_setup or hand_setup rejected the random parameters\n", NQ);
            return 0;
        }
        for (k = 0; k < K; ++k) {
            const entry *e = &tab[k];
            double so[STEP_OUT_LEN], t_id[NQ], h_id[NQ], t_api[NQ], t_hand[NQ];
            const double *tau = so + STEP_OFF_TAU, *zn = so + STEP_OFF_Z_NEXT;
            double *res[WLEN(STEP_SZ_RES)], *res_id[WLEN(ID_SZ_RES)];
            int i;
#if NQ == 2
            const double *s = so + STEP_OFF_S, *sw = so + STEP_OFF_TAU_SW;
#endif
            for (i = 0; i < WLEN(STEP_SZ_RES); ++i) res[i] = spare;
            STEP_FILL_RES(res, so);
            STEP_K(step_arg[k], res, iw, wk, 0);
            STEP_PROTECT(so, e);
            for (i = 0; i < WLEN(ID_SZ_RES); ++i) res_id[i] = spare;
            ID_FILL_RES(res_id, t_id);
            ID_K(id_arg[k], res_id, iw, wk, 0);
            hand_rnea(e->q, e->qd, e->v, e->p, h_id);
            diff_add(&d_id, t_id, h_id, NQ);
            if (SMC(_step)(&api_state[k], &api_input[k], e->dt, t_api) != SMC_OK) {
                api_status_ok = 0;
            }
            diff_add(&d_api_tau, tau, t_api, NQ);
            diff_add(&d_api_z, zn, api_state[k].z, NQ);
            if (hand_step(&hand_state[k], &api_input[k], e->dt, t_hand) != HAND_OK) {
                hand_status_ok = 0;
            }
            diff_add(&r_tau, t_api, t_hand, NQ);
            diff_add(&r_z, api_state[k].z, hand_state[k].z, NQ);
            diff_add(&r_s, api_state[k].s, hand_state[k].s, NQ);
            diff_add(&r_sw, api_state[k].tau_sw, hand_state[k].tau_sw, NQ);
#if NQ == 2
            {
                double h_tau[2], h_zn[2], h_s[2], h_sw[2];
                hand_ctrl2_step(e->q, e->qd, e->qdd, e->ref, e->z, e->dt, e->p, e->kp, e->kv, e->w,
                                e->tau_max, e->z_max, e->freeze, h_tau, h_zn, h_s, h_sw);
                diff_add(&d_tau, tau, h_tau, 2);
                diff_add(&d_zn, zn, h_zn, 2);
                diff_add(&d_s, s, h_s, 2);
                diff_add(&d_sw, sw, h_sw, 2);
            }
#endif
        }
    }
    printf("\"check_seeds\": %d, \"checks\": {", CHECK_SEEDS);
    ok &= report("inverse_dynamics: kernel vs hand_rnea", &d_id, &first);
#if NQ == 2
    ok &= report("step tau: kernel vs hand_ctrl2", &d_tau, &first);
    ok &= report("step z_next: kernel vs hand_ctrl2", &d_zn, &first);
    ok &= report("step s: kernel vs hand_ctrl2", &d_s, &first);
    ok &= report("step tau_sw: kernel vs hand_ctrl2", &d_sw, &first);
#endif
    ok &= report("api smc_step tau vs kernel", &d_api_tau, &first);
    ok &= report("api smc_step z vs kernel z_next", &d_api_z, &first);
    ok &= report("step tau: api smc_step vs hand_ctrl rnea", &r_tau, &first);
    ok &= report("step z: api smc_step vs hand_ctrl rnea", &r_z, &first);
    ok &= report("step s: api smc_step vs hand_ctrl rnea", &r_s, &first);
    ok &= report("step tau_sw: api smc_step vs hand_ctrl rnea", &r_sw, &first);
    if (!api_status_ok) fprintf(stderr, "bench_main n=%d: smc_step returned an error\n", NQ);
    if (!hand_status_ok) fprintf(stderr, "bench_main n=%d: hand_step returned an error\n", NQ);
    ok &= api_status_ok & hand_status_ok;
    printf("}, ");
    return ok;
}

/* ---------------------------------------------------------------- timed variants */
static double run_k_step(long reps)
{
    double so[STEP_OUT_LEN], acc = 0.0;
    const double *tau = so + STEP_OFF_TAU, *zn = so + STEP_OFF_Z_NEXT, *s = so + STEP_OFF_S;
    const double *sw = so + STEP_OFF_TAU_SW;
    double *res[WLEN(STEP_SZ_RES)];
    int iw[WLEN(STEP_SZ_IW)];
    double wk[WLEN(STEP_SZ_W)];
    long r;
    int i;
    for (i = 0; i < WLEN(STEP_SZ_RES); ++i) res[i] = spare;
    STEP_FILL_RES(res, so);
    for (r = 0; r < reps; ++r) {
        STEP_K(step_arg[r & (K - 1)], res, iw, wk, 0);
        STEP_PROTECT(so, &tab[r & (K - 1)]);
        acc += tau[0] + zn[NQ - 1] + s[0] + sw[NQ - 1];
    }
    return acc;
}

static double run_api_step(long reps)
{
    double tau[NQ], acc = 0.0;
    long r;
    for (r = 0; r < reps; ++r) {
        const int k = (int)(r & (K - 1));
        acc += (double)SMC(_step)(&api_state[k], &api_input[k], tab[k].dt, tau);
        acc += tau[0] + api_state[k].tau_sw[NQ - 1];
    }
    return acc;
}

static double run_hand_rnea_step(long reps)
{
    double tau[NQ], acc = 0.0;
    long r;
    for (r = 0; r < reps; ++r) {
        const int k = (int)(r & (K - 1));
        acc += (double)hand_step(&hand_state[k], &api_input[k], tab[k].dt, tau);
        acc += tau[0] + hand_state[k].tau_sw[NQ - 1];
    }
    return acc;
}

static double run_k_id(long reps)
{
    double tau[NQ], acc = 0.0;
    double *res[WLEN(ID_SZ_RES)];
    int iw[WLEN(ID_SZ_IW)];
    double wk[WLEN(ID_SZ_W)];
    long r;
    int i;
    for (i = 0; i < WLEN(ID_SZ_RES); ++i) res[i] = spare;
    ID_FILL_RES(res, tau);
    for (r = 0; r < reps; ++r) {
        ID_K(id_arg[r & (K - 1)], res, iw, wk, 0);
        acc += tau[0] + tau[NQ - 1];
    }
    return acc;
}

static double run_hand_rnea(long reps)
{
    double tau[NQ], acc = 0.0;
    long r;
    for (r = 0; r < reps; ++r) {
        const entry *e = &tab[r & (K - 1)];
        hand_rnea(e->q, e->qd, e->v, e->p, tau);
        acc += tau[0] + tau[NQ - 1];
    }
    return acc;
}

#if NQ == 2
static double run_hand_step(long reps)
{
    double tau[2], zn[2], s[2], sw[2], acc = 0.0;
    long r;
    for (r = 0; r < reps; ++r) {
        const entry *e = &tab[r & (K - 1)];
        hand_ctrl2_step(e->q, e->qd, e->qdd, e->ref, e->z, e->dt, e->p, e->kp, e->kv, e->w,
                        e->tau_max, e->z_max, e->freeze, tau, zn, s, sw);
        acc += tau[0] + zn[1] + s[0] + sw[1];
    }
    return acc;
}

static double run_hand_step_checked(long reps)
{
    double tau[2], zn[2], s[2], sw[2], acc = 0.0;
    long r;
    for (r = 0; r < reps; ++r) {
        const entry *e = &tab[r & (K - 1)];
        acc += (double)hand_ctrl2_step_checked(e->q, e->qd, e->qdd, e->ref, e->z, e->dt, e->p, e->kp, e->kv,
                                               e->w, e->tau_max, e->z_max, e->freeze, tau, zn, s, sw);
        acc += tau[0] + zn[1] + s[0] + sw[1];
    }
    return acc;
}
#endif

typedef struct {
    const char *name;
    double (*run)(long);
    long reps;
} variant;

static variant variants[] = {
    {"k_step", run_k_step, 0},
    {"api_step", run_api_step, 0},
    {"hand_rnea_step", run_hand_rnea_step, 0},
#if NQ == 2
    {"hand_step", run_hand_step, 0},
    {"hand_step_checked", run_hand_step_checked, 0},
#endif
    {"k_id", run_k_id, 0},
    {"hand_rnea", run_hand_rnea, 0},
};
#define NV ((int)(sizeof(variants) / sizeof(variants[0])))

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static double timed(variant *v, long reps)
{
    double t0 = now_ns(), acc, t1;
    acc = v->run(reps);
    t1 = now_ns();
    sink = sink + acc;
    return t1 - t0;
}

/* reps such that one chunk takes about target_ns; the doubling loop is the warm-up */
static void calibrate(variant *v, double target_ns)
{
    long reps = 64;
    double t = timed(v, reps);
    while (t < 0.25 * target_ns && reps < (1L << 40)) {
        reps *= 2;
        t = timed(v, reps);
    }
    reps = (long)((double)reps * target_ns / (t > 1.0 ? t : 1.0));
    if (reps < 16) reps = 16;
    for (t = 0.0; t < 20e6; ) t += timed(v, reps);   /* >= 20 ms of warm-up at full length */
    v->reps = reps;
}

#define MAX_BATCHES 64
#define MAX_ROUNDS 64

int main(int argc, char **argv)
{
    int batches = argc > 1 ? atoi(argv[1]) : 15;
    int rounds = argc > 2 ? atoi(argv[2]) : 21;
    double chunk_us = argc > 3 ? atof(argv[3]) : 300.0;
    static double ns[MAX_BATCHES][MAX_ROUNDS][16];
    int b, r, j, ok;
    unsigned long long seed = argc > 4 ? strtoull(argv[4], 0, 10) : 0ULL;
    if (batches < 1 || batches > MAX_BATCHES || rounds < 1 || rounds > MAX_ROUNDS || !(chunk_us > 0.0)) {
        fprintf(stderr, "usage: %s [batches 1..64] [rounds 1..64] [chunk_us] [seed]\n", argv[0]);
        return 2;
    }
    printf("{\"n\": %d, \"table\": %d, \"tolerance_rel\": %.0e, ", NQ, K, TOL_REL);
    ok = run_checks(seed);
    seed_table(seed);                                /* the timed table: the first checked one */
    if (!reset_api_states()) return 3;
    for (j = 0; j < NV; ++j) calibrate(&variants[j], chunk_us * 1e3);
    for (b = 0; b < batches; ++b) {
        for (r = 0; r < rounds; ++r) {
            for (j = 0; j < NV; ++j) {
                const int jv = (b + r + j) % NV;          /* order rotated every round */
                variant *v = &variants[jv];
                ns[b][r][jv] = timed(v, v->reps) / (double)v->reps;
            }
        }
    }
    printf("\"ok\": %s, \"batches\": %d, \"rounds\": %d, \"chunk_us\": %g, \"variants\": {",
           ok ? "true" : "false", batches, rounds, chunk_us);
    for (j = 0; j < NV; ++j) {
        printf("%s\"%s\": {\"reps\": %ld, \"ns\": [", j ? ", " : "", variants[j].name, variants[j].reps);
        for (b = 0; b < batches; ++b) {
            printf("%s[", b ? ", " : "");
            for (r = 0; r < rounds; ++r) printf("%s%.3f", r ? ", " : "", ns[b][r][j]);
            printf("]");
        }
        printf("]}");
    }
    printf("}}\n");
    return ok ? 0 : 3;
}
