/* fuzz_smc.c -- libFuzzer harness for any generated smcN library (host only).
 *
 * Build (N = number of links; the generated folder on the include path):
 *   clang -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -std=c99 \
 *         -DSMC_N=2 -Igenerated/n2 -Iruntime_c tools/fuzz/c/fuzz_smc.c generated/n2/smc2.c \
 *         generated/n2/smc2_kernels.c generated/n2/smc_runtime.c -lm -o fuzz_smc2
 *   (add -DSMC_REAL_FLOAT for the float library; `make fuzz N=2 SECONDS=60` does it all)
 * Without -fsanitize=fuzzer, -DSMC_FUZZ_MAIN adds a main() that runs the files named on the
 * command line once each (for valgrind or a debugger); -DSMC_FUZZ_TRACE prints every call's
 * status on stderr.
 *
 * Input: byte 0 selects the entry point and the mode,
 *   bits 0-2  op: 0 update + step, 1 forward_dynamics, 2 inverse_dynamics, 3 sim_step,
 *                 4 setup, 5 setup + a sequence of steps (and updates), 6 a sequence of sim_steps,
 *                 7 smc_status_str / smc_law_str / smc_switching_str of a raw int
 *   bits 3-5  001: the state estimator instead (smcN_estimator_setup, then up to 64 smcN_estimate;
 *             RAW: estimator params and each sample's q, tau, dt from the bytes; PERTURB: the
 *             default params and samples stepping by small byte-sized increments)
 *             010: the adaptive law (smcN_adaptive_setup on the default chain, smcN_adaptive_set_theta
 *             once, then up to 64 smcN_adaptive_step; RAW: its params, the theta and each
 *             sample's input and dt from the bytes; PERTURB: SMCN_ADAPTIVE_PARAMS_DEFAULT with one
 *             byte-sized scaling of a gain, bound or theta0 entry, then inputs stepping by bytes)
 *   bit 6     one required pointer argument is NULL (which: the next byte)
 *   bit 7     mode: 0 RAW -- the following bytes are memcpy'd into the structs the op uses
 *                   (smcN_params, smcN_ctrl, smcN_input, smcN_chain, smcN_sim_input,
 *                   smcN_sim_state, vectors) and into dt, in that order, zero-filled when
 *                   the input runs out, so every bit of every field (ints law, switching,
 *                   freeze_on_saturation, status; NaN, inf, denormal payloads) is reachable;
 *                   1 PERTURB -- start from valid values (SMCN_PARAMS_DEFAULT,
 *                   SMCN_PLANT_DEFAULT, a set-up controller, moderate measurements) and
 *                   apply records [field id][element][kind][payload] (see perturb()), so
 *                   that successful steps and their deep paths are exercised too.  In the
 *                   sequence ops a record with field id 0xff runs one more step, 0xfe an
 *                   smcN_update with the params as they are then.
 *
 * After every call the documented contract of smcN.h / smc_runtime.h is checked and the
 * harness aborts (with a line on stderr naming the violated clause) on any violation:
 *   - the status is in [0, SMC_STATUS_COUNT) and smc_status_str() of it is not NULL;
 *   - SMC_OK only for documented-valid arguments: params (l, m > 0; I, w, tau_max, z_max >= 0;
 *     phi > 0 for sat/tanh; everything finite; law, switching, freeze_on_saturation in range),
 *     chains, dt finite and > 0, finite measurements, references and states;
 *   - a NULL required pointer gives SMC_E_NULL;
 *   - const inputs (params, chain, input, vectors) are not modified;
 *   - step: ctrl.status = the status returned; SMC_OK only for a controller set up (or
 *     updated) with valid params; on SMC_OK tau_out, z, s, tau_sw, tau are finite, tau_out =
 *     ctrl.tau, |tau_out_i| <= tau_max_i where set, and |z_i| <= z_max_i where set (dsmc and
 *     ct; the conventional laws carry z over untouched), with the params of that setup; on an
 *     error tau_out holds the safe torque (the previous ctrl.tau_i where finite, else 0; 0 when
 *     ctrl is NULL) and the whole ctrl but its status is unchanged (byte comparison);
 *   - setup: on SMC_OK z, s, tau_sw, tau are zero and the status SMC_OK; update: on SMC_OK
 *     z, s, tau_sw, tau are unchanged; on an error of either ctrl.status is the status and
 *     the rest of ctrl is unchanged;
 *   - forward/inverse dynamics: on SMC_OK the outputs are finite;
 *   - sim_step: on SMC_OK x and out (tau, tau_sw, s) are finite, |tau_i| <= tau_max_i and
 *     |z_i| <= z_max_i where set; on an error x (and out) are unchanged.
 *   - adaptive: setup gives SMC_OK only for valid params (c, k, phi, gamma > 0; ks, tau_max >= 0;
 *     lo < hi with lo > 0 on the J; theta0 in [lo, hi]; all finite), and then theta = theta0;
 *     set_theta SMC_OK only for a set-up object and theta in [lo, hi]; step SMC_OK only for a
 *     set-up object, dt finite and > 0, a finite input, and then theta in [lo, hi], tau finite
 *     and within tau_max where set, tau_out = a.tau; on an error of any of them the object is
 *     unchanged but its status, and step's tau_out holds the safe torque; const inputs unchanged.
 */
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "smc_n.h"

#define NQ SMC_N

typedef SMC_FN(params) params_t;
typedef SMC_FN(ctrl) state_t;
typedef SMC_FN(input) input_t;
typedef SMC_FN(chain) chain_t;
typedef SMC_FN(sim_state) sim_state_t;
typedef SMC_FN(sim_input) sim_input_t;
typedef SMC_FN(sim_output) sim_output_t;

#ifdef SMC_REAL_FLOAT
#define REAL_MIN FLT_MIN
#define REAL_MAX FLT_MAX
#define REAL_EPS FLT_EPSILON
#else
#define REAL_MIN DBL_MIN
#define REAL_MAX DBL_MAX
#define REAL_EPS DBL_EPSILON
#endif

#define MAX_SEQ_STEPS 64

/* ---------------------------------------------------------------------------------------- */
/* contract violations                                                                       */
/* ---------------------------------------------------------------------------------------- */
enum { OP_STEP, OP_FD, OP_ID, OP_SIM, OP_INIT, OP_UPDATE, OP_STRINGS, OP_ESTIMATE, OP_ADAPTIVE, OP_COUNT };
static const char *const g_op_names[OP_COUNT] = {
    "step", "forward_dynamics", "inverse_dynamics", "sim_step", "setup", "update", "strings", "estimate",
    "adaptive"
};
static const char *g_op = "?";
static int g_op_id = OP_STRINGS;
/* calls per entry point and status (read by random_calls.c) */
static unsigned long g_calls[OP_COUNT][SMC_STATUS_COUNT];

static void set_op(int id)
{
    g_op_id = id;
    g_op = g_op_names[id];
}

static void violation(const char *what, int st)
{
    fprintf(stderr, "fuzz_smc%d: CONTRACT VIOLATION in %s: %s (status %d = %s)\n", SMC_N, g_op, what, st,
            (st >= 0 && st < SMC_STATUS_COUNT) ? smc_status_str(st) : "out of range");
    abort();
}

#define REQUIRE(cond, what, st) do { if (!(cond)) violation(what, st); } while (0)

static int finite_n(const smc_real *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(x[i])) return 0;
    }
    return 1;
}

/* |x_i| <= limit_i wherever limit_i > 0 (0 = no limit) */
static int bounded_n(const smc_real *x, const smc_real *limit, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (limit[i] > 0 && !(fabs((double)x[i]) <= (double)limit[i])) return 0;
    }
    return 1;
}

/* The documented validity of the arguments (smcN.h field comments, smc_status): a call may
 * only return SMC_OK when these hold (an overflow may still fail a valid call). */
static int nonneg_n(const smc_real *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!(isfinite(x[i]) && x[i] >= 0)) return 0;
    }
    return 1;
}

static int positive_n(const smc_real *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!(isfinite(x[i]) && x[i] > 0)) return 0;
    }
    return 1;
}

static int sign_n(const smc_real *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!(x[i] == 1 || x[i] == -1)) return 0;
    }
    return 1;
}

static int chain_ok(const chain_t *c)
{
    return positive_n(c->l, NQ) && positive_n(c->m, NQ) && finite_n(c->lc, NQ) && nonneg_n(c->I, NQ) &&
           isfinite(c->g) && isfinite(c->gx) && finite_n(c->lcy, NQ) && finite_n(c->offset, NQ) &&
           sign_n(c->sense, NQ) && nonneg_n(c->fv, NQ) && nonneg_n(c->fc, NQ) && nonneg_n(c->armature, NQ);
}

static int params_ok(const params_t *p)
{
    if (!(chain_ok(&p->model) && finite_n(p->kp, NQ) && finite_n(p->kv, NQ) && nonneg_n(p->w, NQ) &&
          finite_n(p->c, NQ) && finite_n(p->phi, NQ) && nonneg_n(p->tau_max, NQ) && nonneg_n(p->z_max, NQ))) {
        return 0;
    }
    if (p->law < 0 || p->law >= SMC_LAW_COUNT) return 0;
    if (p->law == SMC_LAW_DSMC && (p->switching < 0 || p->switching > SMC_SWITCHING_STEP3)) return 0;
    if ((p->law == SMC_LAW_SMC_SAT || p->law == SMC_LAW_SMC_TANH) && !positive_n(p->phi, NQ)) return 0;
    if (p->law == SMC_LAW_STA && !(positive_n(p->kv, NQ) && nonneg_n(p->kp, NQ))) return 0;  /* k1 > 0, k3 >= 0 */
    return p->freeze_on_saturation == 0 || p->freeze_on_saturation == 1;
}

static int dt_ok(smc_real dt) { return isfinite(dt) && dt > 0; }

static int input_ok(const input_t *in)
{
    return finite_n(in->q, NQ) && finite_n(in->qd, NQ) && finite_n(in->qdd, NQ) && finite_n(in->q_ref, NQ) &&
           finite_n(in->qd_ref, NQ) && finite_n(in->qdd_ref, NQ);
}

static int sim_input_ok(const sim_input_t *in)
{
    int k;
    for (k = 0; k < 3; ++k) {
        if (!(finite_n(in->ref[k].q, NQ) && finite_n(in->ref[k].qd, NQ) && finite_n(in->ref[k].qdd, NQ) &&
              finite_n(in->d[k], NQ))) {
            return 0;
        }
    }
    return 1;
}

static void check_status(int st)
{
#ifdef SMC_FUZZ_TRACE
    fprintf(stderr, "%s -> %d\n", g_op, st);
#endif
    REQUIRE(st >= 0 && st < SMC_STATUS_COUNT, "status outside [0, SMC_STATUS_COUNT)", st);
    REQUIRE(smc_status_str(st) != NULL, "smc_status_str returned NULL", st);
    ++g_calls[g_op_id][st];
}

/* ---------------------------------------------------------------------------------------- */
/* the world: every struct and scalar any op uses                                            */
/* ---------------------------------------------------------------------------------------- */
typedef struct {
    params_t params;
    state_t state;        /* the smcN_ctrl */
    params_t active;      /* the params of its last successful setup or update */
    int set_up;           /* 1 when state holds a successful setup */
    input_t input;
    smc_real dt;
    chain_t plant;
    sim_input_t sim_in;
    sim_state_t x;
    smc_real vq[NQ], vqd[NQ], vx[NQ];  /* forward dynamics: q, qd, tau; inverse: q, qd, qdd */
} world_t;

typedef struct {
    const uint8_t *p;
    size_t n;
} reader_t;

static size_t left(const reader_t *r) { return r->n; }

static int take_byte(reader_t *r)
{
    int b;
    if (!r->n) return -1;
    b = r->p[0];
    ++r->p;
    --r->n;
    return b;
}

/* memcpy up to n bytes into dst, zero-filling what the input does not cover */
static void take(reader_t *r, void *dst, size_t n)
{
    size_t k = r->n < n ? r->n : n;
    memcpy(dst, r->p, k);
    memset((char *)dst + k, 0, n - k);
    r->p += k;
    r->n -= k;
}

static void world_defaults(world_t *w)
{
    static const params_t p0 = SMC_MACRO(PARAMS_DEFAULT);
    static const chain_t c0 = SMC_MACRO(PLANT_DEFAULT);
    int i, k;
    memset(w, 0, sizeof(*w));
    w->params = p0;
    w->plant = c0;
    w->set_up = SMC_FN(setup)(&w->state, &w->params) == SMC_OK;
    w->active = w->params;
    w->dt = (smc_real)1e-3;
    for (i = 0; i < NQ; ++i) {
        w->input.q[i] = (smc_real)(0.1 * (i + 1));
        w->input.qd[i] = (smc_real)(-0.05 * i);
        w->input.qdd[i] = (smc_real)0.01;
        w->input.q_ref[i] = (smc_real)1.0;
        w->input.qd_ref[i] = (smc_real)0.2;
        w->input.qdd_ref[i] = (smc_real)-0.1;
        for (k = 0; k < 3; ++k) {
            w->sim_in.ref[k].q[i] = (smc_real)(1.0 + 0.01 * k);
            w->sim_in.ref[k].qd[i] = (smc_real)0.2;
            w->sim_in.ref[k].qdd[i] = (smc_real)-0.1;
            w->sim_in.d[k][i] = (smc_real)(0.5 * k);
        }
        w->x.q[i] = (smc_real)(0.2 * i);
        w->vq[i] = (smc_real)(0.3 * (i + 1));
        w->vqd[i] = (smc_real)0.1;
        w->vx[i] = (smc_real)(i % 2 ? -1.0 : 1.0);
    }
}

/* Perturbable fields, in an order independent of N (field id = index). */
typedef struct {
    void *base;
    int count;   /* elements */
    int is_int;
} field_t;

#define MAX_FIELDS 64
static field_t g_fields[MAX_FIELDS];
static int g_nfields;

static void add_field(void *base, int count, int is_int)
{
    g_fields[g_nfields].base = base;
    g_fields[g_nfields].count = count;
    g_fields[g_nfields].is_int = is_int;
    ++g_nfields;
}

static void build_fields(world_t *w)
{
    int k;
    g_nfields = 0;
    add_field(&w->params.law, 1, 1);                      /*  0 */
    add_field(&w->params.switching, 1, 1);                /*  1 */
    add_field(&w->params.freeze_on_saturation, 1, 1);     /*  2 */
    add_field(&w->dt, 1, 0);                              /*  3 */
    add_field(w->params.model.l, NQ, 0);                  /*  4 */
    add_field(w->params.model.m, NQ, 0);                  /*  5 */
    add_field(w->params.model.lc, NQ, 0);                 /*  6 */
    add_field(w->params.model.I, NQ, 0);                  /*  7 */
    add_field(&w->params.model.g, 1, 0);                  /*  8 */
    add_field(w->params.kp, NQ, 0);                       /*  9 */
    add_field(w->params.kv, NQ, 0);                       /* 10 */
    add_field(w->params.w, NQ, 0);                        /* 11 */
    add_field(w->params.c, NQ, 0);                        /* 12 */
    add_field(w->params.phi, NQ, 0);                      /* 13 */
    add_field(w->params.tau_max, NQ, 0);                  /* 14 */
    add_field(w->params.z_max, NQ, 0);                    /* 15 */
    add_field(w->state.z, NQ, 0);                         /* 16 */
    add_field(w->state.s, NQ, 0);                         /* 17 */
    add_field(w->state.tau_sw, NQ, 0);                    /* 18 */
    add_field(w->state.tau, NQ, 0);                       /* 19 */
    add_field(&w->state.status, 1, 1);                    /* 20 */
    add_field(w->input.q, NQ, 0);                         /* 21 */
    add_field(w->input.qd, NQ, 0);                        /* 22 */
    add_field(w->input.qdd, NQ, 0);                       /* 23 */
    add_field(w->input.q_ref, NQ, 0);                     /* 24 */
    add_field(w->input.qd_ref, NQ, 0);                    /* 25 */
    add_field(w->input.qdd_ref, NQ, 0);                   /* 26 */
    add_field(w->plant.l, NQ, 0);                         /* 27 */
    add_field(w->plant.m, NQ, 0);                         /* 28 */
    add_field(w->plant.lc, NQ, 0);                        /* 29 */
    add_field(w->plant.I, NQ, 0);                         /* 30 */
    add_field(&w->plant.g, 1, 0);                         /* 31 */
    add_field(w->x.q, NQ, 0);                             /* 32 */
    add_field(w->x.qd, NQ, 0);                            /* 33 */
    add_field(w->x.z, NQ, 0);                             /* 34 */
    add_field(w->vq, NQ, 0);                              /* 35 */
    add_field(w->vqd, NQ, 0);                             /* 36 */
    add_field(w->vx, NQ, 0);                              /* 37 */
    for (k = 0; k < 3; ++k) {                             /* 38 + 4 k: ref[k].q, qd, qdd, d[k] */
        add_field(w->sim_in.ref[k].q, NQ, 0);
        add_field(w->sim_in.ref[k].qd, NQ, 0);
        add_field(w->sim_in.ref[k].qdd, NQ, 0);
        add_field(w->sim_in.d[k], NQ, 0);
    }
    add_field(&w->params.model.gx, 1, 0);                 /* 50: the general link */
    add_field(w->params.model.lcy, NQ, 0);                /* 51 */
    add_field(w->params.model.offset, NQ, 0);             /* 52 */
    add_field(w->params.model.sense, NQ, 0);              /* 53 */
    add_field(&w->plant.gx, 1, 0);                        /* 54 */
    add_field(w->plant.lcy, NQ, 0);                       /* 55 */
    add_field(w->plant.offset, NQ, 0);                    /* 56 */
    add_field(w->plant.sense, NQ, 0);                     /* 57 */
    add_field(w->params.model.fv, NQ, 0);                 /* 58: the joint terms */
    add_field(w->params.model.fc, NQ, 0);                 /* 59 */
    add_field(w->params.model.armature, NQ, 0);           /* 60 */
    add_field(w->plant.fv, NQ, 0);                        /* 61 */
    add_field(w->plant.fc, NQ, 0);                        /* 62 */
    add_field(w->plant.armature, NQ, 0);                  /* 63 */
}

static smc_real special_value(int k)
{
    switch (k % 16) {
    case 0: return (smc_real)NAN;
    case 1: return (smc_real)INFINITY;
    case 2: return -(smc_real)INFINITY;
    case 3: return (smc_real)0.0;
    case 4: return -(smc_real)0.0;
    case 5: return REAL_MIN / 4;            /* denormal */
    case 6: return -REAL_MIN / 4;
    case 7: return REAL_MIN;
    case 8: return REAL_MAX;
    case 9: return -REAL_MAX;
    case 10: return REAL_EPS;
    case 11: return (smc_real)1.0;
    case 12: return (smc_real)-1.0;
    case 13: return (smc_real)1e30;
    case 14: return (smc_real)1e-30;
    default: return (smc_real)-NAN;
    }
}

/* One record [field id][element][kind][payload].  Kinds (kind % 8), for smc_real fields:
 *   0 raw bytes of an smc_real   1 special value (NaN, +-inf, +-0, denormal, max, ...)
 *   2 scale by 2^(int8 / 4)      3 set to int16 / 64      4 negate
 *   5 add int8 / 16              6 set to int8 * 10^(int8 % 40 - 20)   7 copy another field
 * and for int fields: kind even -> raw int bytes, odd -> int8 value.
 * Returns 0 at the end of the input, 2 for a "step now" record, 3 for "update now", 1 otherwise. */
static int perturb(reader_t *r)
{
    int fid = take_byte(r), el, kind, b;
    field_t *f;
    if (fid < 0) return 0;
    if (fid == 0xff) return 2;
    if (fid == 0xfe) return 3;
    f = &g_fields[fid % g_nfields];
    el = take_byte(r);
    kind = take_byte(r);
    if (el < 0 || kind < 0) return 0;
    el %= f->count;
    if (f->is_int) {
        int *pi = (int *)f->base + el;
        if (kind % 2 == 0) {
            take(r, pi, sizeof(int));
        } else {
            b = take_byte(r);
            *pi = (int)(int8_t)(b < 0 ? 0 : b);
        }
        return 1;
    } else {
        smc_real *px = (smc_real *)f->base + el;
        int b2;
        switch (kind % 8) {
        case 0:
            take(r, px, sizeof(smc_real));
            break;
        case 1:
            b = take_byte(r);
            *px = special_value(b < 0 ? 0 : b);
            break;
        case 2:
            b = take_byte(r);
            *px = *px * (smc_real)pow(2.0, (double)(int8_t)(b < 0 ? 0 : b) / 4.0);
            break;
        case 3:
            b = take_byte(r);
            b2 = take_byte(r);
            *px = (smc_real)((double)(int16_t)(uint16_t)(((b < 0 ? 0 : b) << 8) | (b2 < 0 ? 0 : b2)) / 64.0);
            break;
        case 4:
            *px = -*px;
            break;
        case 5:
            b = take_byte(r);
            *px = *px + (smc_real)((double)(int8_t)(b < 0 ? 0 : b) / 16.0);
            break;
        case 6:
            b = take_byte(r);
            b2 = take_byte(r);
            *px = (smc_real)((double)(int8_t)(b < 0 ? 0 : b) * pow(10.0, (double)((b2 < 0 ? 0 : b2) % 40 - 20)));
            break;
        default: {
            int src = take_byte(r), sel = take_byte(r);
            field_t *g;
            if (src < 0 || sel < 0) return 0;
            g = &g_fields[src % g_nfields];
            if (!g->is_int) *px = ((smc_real *)g->base)[sel % g->count];
            break;
        }
        }
        return 1;
    }
}

/* ---------------------------------------------------------------------------------------- */
/* checked calls                                                                             */
/* ---------------------------------------------------------------------------------------- */
/* null_arg: -1 none, else the index of the required pointer argument passed as NULL */
static int checked_step(world_t *w, int null_arg)
{
    params_t p_copy = w->params;
    input_t in_copy = w->input;
    state_t before = w->state;
    const params_t *ap = &w->active;
    smc_real tau_out[NQ], expect[NQ];
    int st, i;
    set_op(OP_STEP);
    for (i = 0; i < NQ; ++i) {
        tau_out[i] = (smc_real)12345.0;
    }
    st = SMC_FN(step)(null_arg == 0 ? NULL : &w->state, null_arg == 1 ? NULL : &w->input, w->dt,
                      null_arg == 2 ? NULL : tau_out);
    check_status(st);
    REQUIRE(memcmp(&p_copy, &w->params, sizeof(p_copy)) == 0, "params modified", st);
    REQUIRE(memcmp(&in_copy, &w->input, sizeof(in_copy)) == 0, "input modified", st);
    if (null_arg >= 0) {
        REQUIRE(st == SMC_E_NULL, "a NULL argument did not give SMC_E_NULL", st);
    }
    if (null_arg != 0) {
        REQUIRE(w->state.status == st, "ctrl.status is not the returned status", st);
    } else {
        before.status = w->state.status;  /* not passed: nothing may change */
        REQUIRE(memcmp(&before, &w->state, sizeof(before)) == 0, "ctrl not passed but modified", st);
        for (i = 0; i < NQ; ++i) {
            REQUIRE(tau_out[i] == 0, "ctrl NULL but the safe torque in tau_out is not zero", st);
        }
        return st;
    }
    if (st == SMC_OK) {
        REQUIRE(w->set_up, "SMC_OK for a controller that was not set up", st);
        REQUIRE(params_ok(ap), "SMC_OK for a controller set up with invalid params", st);
        REQUIRE(dt_ok(w->dt), "SMC_OK for a dt that is not finite and > 0", st);
        REQUIRE(input_ok(&w->input), "SMC_OK for a non-finite input", st);
        REQUIRE(finite_n(before.z, NQ), "SMC_OK for a non-finite ctrl.z", st);
        REQUIRE(finite_n(tau_out, NQ), "SMC_OK with non-finite tau_out", st);
        REQUIRE(finite_n(w->state.z, NQ), "SMC_OK with non-finite ctrl.z", st);
        REQUIRE(finite_n(w->state.s, NQ), "SMC_OK with non-finite ctrl.s", st);
        REQUIRE(finite_n(w->state.tau_sw, NQ), "SMC_OK with non-finite ctrl.tau_sw", st);
        REQUIRE(finite_n(w->state.tau, NQ), "SMC_OK with non-finite ctrl.tau", st);
        REQUIRE(memcmp(tau_out, w->state.tau, sizeof(tau_out)) == 0, "SMC_OK but tau_out != ctrl.tau", st);
        REQUIRE(bounded_n(tau_out, ap->tau_max, NQ), "SMC_OK but |tau_out_i| > tau_max_i", st);
        if (ap->law == SMC_LAW_DSMC || ap->law == SMC_LAW_CT || ap->law == SMC_LAW_STA) {  /* other laws carry z over */
            REQUIRE(bounded_n(w->state.z, ap->z_max, NQ), "SMC_OK but |z_i| > z_max_i", st);
        }
    } else {
        if (null_arg != 2) {
            for (i = 0; i < NQ; ++i) {
                expect[i] = isfinite(before.tau[i]) ? before.tau[i] : (smc_real)0.0;
            }
            REQUIRE(memcmp(tau_out, expect, sizeof(expect)) == 0, "error without the safe torque in tau_out", st);
        }
        before.status = w->state.status;
        REQUIRE(memcmp(&before, &w->state, sizeof(before)) == 0, "error but ctrl changed", st);
    }
    return st;
}

/* setup (update = 0) or update (1) of w->state with w->params */
static int checked_setup(world_t *w, int null_arg, int update)
{
    params_t p_copy = w->params;
    state_t before = w->state;
    int st, i;
    set_op(update ? OP_UPDATE : OP_INIT);
    if (update) {
        st = SMC_FN(update)(null_arg == 0 ? NULL : &w->state, null_arg == 1 ? NULL : &w->params);
    } else {
        st = SMC_FN(setup)(null_arg == 0 ? NULL : &w->state, null_arg == 1 ? NULL : &w->params);
    }
    check_status(st);
    REQUIRE(memcmp(&p_copy, &w->params, sizeof(p_copy)) == 0, "params modified", st);
    if (null_arg >= 0) {
        REQUIRE(st == SMC_E_NULL, "a NULL argument did not give SMC_E_NULL", st);
        if (null_arg == 0) return st;
    }
    REQUIRE(w->state.status == st, "ctrl.status is not the returned status", st);
    if (st == SMC_OK) {
        REQUIRE(params_ok(&w->params), "SMC_OK for invalid params", st);
        if (update) {
            REQUIRE(w->set_up, "update SMC_OK for a controller that was not set up", st);
            REQUIRE(w->params.law == w->active.law, "update SMC_OK for another law", st);
            REQUIRE(memcmp(before.z, w->state.z, sizeof(before.z)) == 0 &&
                    memcmp(before.tau, w->state.tau, sizeof(before.tau)) == 0 &&
                    memcmp(before.s, w->state.s, sizeof(before.s)) == 0 &&
                    memcmp(before.tau_sw, w->state.tau_sw, sizeof(before.tau_sw)) == 0,
                    "update SMC_OK but the state changed", st);
        } else {
            for (i = 0; i < NQ; ++i) {
                REQUIRE(w->state.z[i] == 0 && w->state.s[i] == 0 && w->state.tau_sw[i] == 0 && w->state.tau[i] == 0,
                        "setup SMC_OK but the state is not reset to zero", st);
            }
        }
        w->active = w->params;
        w->set_up = 1;
    } else {
        before.status = st;
        REQUIRE(memcmp(&before, &w->state, sizeof(before)) == 0, "error but ctrl changed", st);
    }
    return st;
}

static int checked_dynamics(world_t *w, int inverse, int null_arg)
{
    chain_t c_copy = w->plant;
    smc_real q[NQ], qd[NQ], v[NQ], out[NQ];
    int st;
    set_op(inverse ? OP_ID : OP_FD);
    memcpy(q, w->vq, sizeof(q));
    memcpy(qd, w->vqd, sizeof(qd));
    memcpy(v, w->vx, sizeof(v));
    memset(out, 0, sizeof(out));
    if (inverse) {
        st = SMC_FN(inverse_dynamics)(null_arg == 0 ? NULL : &w->plant, null_arg == 1 ? NULL : w->vq,
                                      null_arg == 2 ? NULL : w->vqd, null_arg == 3 ? NULL : w->vx,
                                      null_arg == 4 ? NULL : out);
    } else {
        st = SMC_FN(forward_dynamics)(null_arg == 0 ? NULL : &w->plant, null_arg == 1 ? NULL : w->vq,
                                      null_arg == 2 ? NULL : w->vqd, null_arg == 3 ? NULL : w->vx,
                                      null_arg == 4 ? NULL : out);
    }
    check_status(st);
    REQUIRE(memcmp(&c_copy, &w->plant, sizeof(c_copy)) == 0, "chain modified", st);
    REQUIRE(memcmp(q, w->vq, sizeof(q)) == 0 && memcmp(qd, w->vqd, sizeof(qd)) == 0 &&
            memcmp(v, w->vx, sizeof(v)) == 0, "an input vector was modified", st);
    if (null_arg >= 0) {
        REQUIRE(st == SMC_E_NULL, "a NULL argument did not give SMC_E_NULL", st);
    }
    if (st == SMC_OK) {
        REQUIRE(chain_ok(&w->plant), "SMC_OK for an invalid chain", st);
        REQUIRE(finite_n(q, NQ) && finite_n(qd, NQ) && finite_n(v, NQ), "SMC_OK for a non-finite input", st);
        REQUIRE(finite_n(out, NQ), "SMC_OK with a non-finite output", st);
    }
    return st;
}

static int checked_sim_step(world_t *w, int null_arg, int with_out)
{
    params_t p_copy = w->params;
    chain_t c_copy = w->plant;
    sim_input_t in_copy = w->sim_in;
    sim_state_t x_before = w->x;
    sim_output_t out, out_before;
    int st;
    set_op(OP_SIM);
    memset(&out, 0x5a, sizeof(out));
    out_before = out;
    st = SMC_FN(sim_step)(null_arg == 0 ? NULL : &w->params, null_arg == 1 ? NULL : &w->plant,
                          null_arg == 2 ? NULL : &w->sim_in, w->dt, null_arg == 3 ? NULL : &w->x,
                          with_out ? &out : NULL);
    check_status(st);
    REQUIRE(memcmp(&p_copy, &w->params, sizeof(p_copy)) == 0, "params modified", st);
    REQUIRE(memcmp(&c_copy, &w->plant, sizeof(c_copy)) == 0, "plant modified", st);
    REQUIRE(memcmp(&in_copy, &w->sim_in, sizeof(in_copy)) == 0, "sim input modified", st);
    if (null_arg >= 0) {
        REQUIRE(st == SMC_E_NULL, "a NULL argument did not give SMC_E_NULL", st);
    }
    if (st == SMC_OK) {
        REQUIRE(params_ok(&w->params), "SMC_OK for invalid params", st);
        REQUIRE(chain_ok(&w->plant), "SMC_OK for an invalid plant", st);
        REQUIRE(dt_ok(w->dt), "SMC_OK for a dt that is not finite and > 0", st);
        REQUIRE(sim_input_ok(&w->sim_in), "SMC_OK for a non-finite sim input", st);
        REQUIRE(finite_n(x_before.q, NQ) && finite_n(x_before.qd, NQ) && finite_n(x_before.z, NQ),
                "SMC_OK for a non-finite x", st);
        REQUIRE(finite_n(w->x.q, NQ) && finite_n(w->x.qd, NQ) && finite_n(w->x.z, NQ),
                "SMC_OK with a non-finite x", st);
        REQUIRE(bounded_n(w->x.z, w->params.z_max, NQ), "SMC_OK but |z_i| > z_max_i", st);
        if (with_out) {
            REQUIRE(finite_n(out.tau, NQ), "SMC_OK with non-finite out.tau", st);
            REQUIRE(finite_n(out.tau_sw, NQ), "SMC_OK with non-finite out.tau_sw", st);
            REQUIRE(finite_n(out.s, NQ), "SMC_OK with non-finite out.s", st);
            REQUIRE(bounded_n(out.tau, w->params.tau_max, NQ), "SMC_OK but |out.tau_i| > tau_max_i", st);
        }
    } else {
        REQUIRE(memcmp(&x_before, &w->x, sizeof(x_before)) == 0, "error but x changed", st);
        REQUIRE(memcmp(&out_before, &out, sizeof(out)) == 0, "error but out changed", st);
    }
    return st;
}

static void checked_strings(int v)
{
    set_op(OP_STRINGS);
    REQUIRE(smc_status_str(v) != NULL, "smc_status_str returned NULL", v);
    REQUIRE(smc_law_str(v) != NULL, "smc_law_str returned NULL", v);
    REQUIRE(smc_switching_str(v) != NULL, "smc_switching_str returned NULL", v);
    if (v >= 0 && v < SMC_STATUS_COUNT) {
        REQUIRE(strcmp(smc_status_str(v), "unknown status") != 0, "a valid status has no text", v);
    }
}

#if SMC_MACRO(HAS_ESTIMATOR)
typedef SMC_FN(estimator_params) est_params_t;
typedef SMC_FN(estimator) est_t;

/* everything but the status field of two estimators is equal */
static int est_same_but_status(const est_t *a, const est_t *b)
{
    size_t off = offsetof(est_t, status);
    return memcmp(a, b, off) == 0 &&
           memcmp((const char *)a + off + sizeof(int), (const char *)b + off + sizeof(int),
                  sizeof(est_t) - off - sizeof(int)) == 0;
}

/* setup, then a sequence of estimates; the contract of smcN_estimator_setup / smcN_estimate */
static void checked_estimator(reader_t *r, int raw, int null_arg)
{
    static const est_params_t p0 = SMC_MACRO(ESTIMATOR_PARAMS_DEFAULT);
    est_params_t p = p0, pc;
    est_t e, before;
    input_t in, in_before;
    smc_real q[NQ], tau[NQ], qc[NQ], tc[NQ], dt = (smc_real)1e-3;
    int st, k, i, set_up;
    set_op(OP_ESTIMATE);
    memset(&e, 0, sizeof(e));
    memset(&in, 0, sizeof(in));
    if (raw) take(r, &p, sizeof(p));
    pc = p;
    before = e;
    st = SMC_FN(estimator_setup)(&e, &p);
    check_status(st);
    REQUIRE(memcmp(&p, &pc, sizeof(p)) == 0, "estimator_setup modified its params", st);
    REQUIRE(e.status == st, "est.status is not the status returned", st);
    if (st != SMC_OK) {
        REQUIRE(est_same_but_status(&e, &before), "a failed estimator_setup changed the estimator", st);
    }
    REQUIRE(raw || st == SMC_OK, "estimator_setup refused the default params", st);
    set_up = st == SMC_OK;
    for (i = 0; i < NQ; ++i) {
        q[i] = (smc_real)0.5;
        tau[i] = (smc_real)0.0;
    }
    for (k = 0; k < MAX_SEQ_STEPS && left(r); ++k) {
        int nul = k == 0 ? null_arg : -1, args_ok;
        if (raw) {
            take(r, q, sizeof(q));
            take(r, tau, sizeof(tau));
            take(r, &dt, sizeof(dt));
        } else {
            for (i = 0; i < NQ; ++i) {
                q[i] += (smc_real)((signed char)take_byte(r)) * (smc_real)1e-5;
                tau[i] = (smc_real)((signed char)take_byte(r)) * (smc_real)0.05;
            }
        }
        memcpy(qc, q, sizeof(q));
        memcpy(tc, tau, sizeof(tau));
        before = e;
        in_before = in;
        st = SMC_FN(estimate)(nul == 0 ? NULL : &e, nul == 1 ? NULL : q, nul == 2 ? NULL : tau, dt,
                              nul == 3 ? NULL : &in);
        check_status(st);
        REQUIRE(memcmp(q, qc, sizeof(q)) == 0 && memcmp(tau, tc, sizeof(tau)) == 0,
                "estimate modified its inputs", st);
        if (nul >= 0) {
            REQUIRE(st == SMC_E_NULL, "a NULL argument did not give SMC_E_NULL", st);
        }
        if (nul != 0) {
            REQUIRE(e.status == st, "est.status is not the status returned", st);
        }
        args_ok = finite_n(q, NQ) && finite_n(tau, NQ) && dt_ok(dt);
        if (st == SMC_OK) {
            REQUIRE(set_up && args_ok, "SMC_OK for an estimator not set up or invalid arguments", st);
            REQUIRE(finite_n(in.q, NQ) && finite_n(in.qd, NQ) && finite_n(in.qdd, NQ), "non-finite estimate", st);
            REQUIRE(memcmp(in.q, e.q, sizeof(in.q)) == 0 && memcmp(in.qd, e.qd, sizeof(in.qd)) == 0 &&
                    memcmp(in.qdd, e.qdd, sizeof(in.qdd)) == 0, "in->q, qd, qdd differ from est's", st);
            REQUIRE(memcmp(in.q_ref, in_before.q_ref, 3 * sizeof(in.q_ref)) == 0, "estimate touched the reference", st);
        } else {
            REQUIRE(est_same_but_status(&e, &before), "a failed estimate changed the estimator", st);
            REQUIRE(memcmp(&in, &in_before, sizeof(in)) == 0, "a failed estimate changed the input", st);
        }
    }
}
#endif

/* ---------------------------------------------------------------------------------------- */
/* the adaptive law (smcN_adaptive_*)                                                       */
/* ---------------------------------------------------------------------------------------- */
typedef SMC_FN(adaptive_params) ad_params_t;
typedef SMC_FN(adaptive) ad_t;
#define NTH SMC_MACRO(NTHETA_BASE)

static int ad_same_but_status(const ad_t *a, const ad_t *b)
{
    size_t off = offsetof(ad_t, status);
    return memcmp(a, b, off) == 0 &&
           memcmp((const char *)a + off + sizeof(int), (const char *)b + off + sizeof(int),
                  sizeof(ad_t) - off - sizeof(int)) == 0;
}

static int ad_params_ok(const ad_params_t *p)
{
    int i;
    if (!(positive_n(p->c, NQ) && positive_n(p->k, NQ) && nonneg_n(p->ks, NQ) && positive_n(p->phi, NQ) &&
          nonneg_n(p->tau_max, NQ) && positive_n(p->gamma, NTH) && finite_n(p->lo, NTH) && finite_n(p->hi, NTH))) {
        return 0;
    }
    for (i = 0; i < NTH; ++i) {
        if (!(p->lo[i] < p->hi[i] && (i >= NQ || p->lo[i] > 0) && p->theta0[i] >= p->lo[i] &&
              p->theta0[i] <= p->hi[i])) {
            return 0;
        }
    }
    return 1;
}

static int in_box(const smc_real *th, const ad_params_t *p)
{
    int i;
    for (i = 0; i < NTH; ++i) {
        if (!(th[i] >= p->lo[i] && th[i] <= p->hi[i])) return 0;
    }
    return 1;
}

static void checked_adaptive(reader_t *r, int raw, int null_arg)
{
    static const ad_params_t p0 = SMC_MACRO(ADAPTIVE_PARAMS_DEFAULT);
    static const params_t d0 = SMC_MACRO(PARAMS_DEFAULT);
    ad_params_t p = p0, pc;
    chain_t model = d0.model, mc;
    ad_t a, before;
    input_t in, inc;
    smc_real th[NTH], thc[NTH], tau[NQ], dt = (smc_real)1e-3;
    int st, k, i, set_up, valid;
    set_op(OP_ADAPTIVE);
    memset(&a, 0, sizeof(a));
    memset(&in, 0, sizeof(in));
    if (raw) {
        take(r, &p, sizeof(p));
    } else {  /* one entry of the param struct scaled by a signed byte / 16 (0 and negatives reachable) */
        int b = take_byte(r), f = take_byte(r);
        smc_real *x = (smc_real *)(void *)&p;
        int nx = (int)(sizeof(p) / sizeof(smc_real));
        if (b >= 0 && f >= 0) x[b % nx] *= (smc_real)((signed char)f) / (smc_real)16.0;
    }
    pc = p;
    mc = model;
    before = a;
    st = SMC_FN(adaptive_setup)(null_arg == 0 ? NULL : &a, null_arg == 1 ? NULL : &model, null_arg == 2 ? NULL : &p);
    check_status(st);
    REQUIRE(memcmp(&p, &pc, sizeof(p)) == 0 && memcmp(&model, &mc, sizeof(model)) == 0,
            "adaptive_setup modified its params or chain", st);
    if (null_arg >= 0) {
        REQUIRE(st == SMC_E_NULL, "a NULL argument did not give SMC_E_NULL", st);
    }
    if (null_arg != 0) {
        REQUIRE(a.status == st, "a.status is not the status returned", st);
    }
    valid = ad_params_ok(&p);
    if (st == SMC_OK) {
        REQUIRE(valid, "SMC_OK from adaptive_setup for invalid params", st);
        REQUIRE(memcmp(a.theta, p.theta0, sizeof(a.theta)) == 0, "adaptive_setup: theta is not theta0", st);
    } else {
        REQUIRE(ad_same_but_status(&a, &before), "a failed adaptive_setup changed the object", st);
        REQUIRE(null_arg >= 0 || raw || !valid, "adaptive_setup refused valid params", st);
    }
    set_up = st == SMC_OK;
    /* set_theta once: raw bytes, or theta0 moved by a byte-sized step (out of the box reachable) */
    memcpy(th, p.theta0, sizeof(th));
    if (raw) {
        take(r, th, sizeof(th));
    } else {
        for (i = 0; i < NTH; ++i) th[i] += (smc_real)((signed char)take_byte(r)) * (smc_real)0.05;
    }
    memcpy(thc, th, sizeof(th));
    before = a;
    st = SMC_FN(adaptive_set_theta)(&a, th);
    check_status(st);
    REQUIRE(memcmp(th, thc, sizeof(th)) == 0, "adaptive_set_theta modified its input", st);
    REQUIRE(a.status == st, "a.status is not the status returned", st);
    if (st == SMC_OK) {
        REQUIRE(set_up && in_box(th, &p), "SMC_OK from adaptive_set_theta outside the box or not set up", st);
        REQUIRE(memcmp(a.theta, th, sizeof(th)) == 0, "adaptive_set_theta: theta not taken", st);
    } else {
        REQUIRE(ad_same_but_status(&a, &before), "a failed adaptive_set_theta changed the object", st);
    }
    for (i = 0; i < NQ; ++i) {
        in.q[i] = (smc_real)0.5;
        in.q_ref[i] = (smc_real)0.4;
        in.qd_ref[i] = (smc_real)0.1;
    }
    for (k = 0; k < MAX_SEQ_STEPS && left(r); ++k) {
        int args_ok;
        if (raw) {
            take(r, &in, sizeof(in));
            take(r, &dt, sizeof(dt));
        } else {
            for (i = 0; i < NQ; ++i) {
                in.q[i] += (smc_real)((signed char)take_byte(r)) * (smc_real)1e-3;
                in.qd[i] += (smc_real)((signed char)take_byte(r)) * (smc_real)1e-2;
            }
        }
        inc = in;
        before = a;
        st = SMC_FN(adaptive_step)(&a, &in, dt, tau);
        check_status(st);
        REQUIRE(memcmp(&in, &inc, sizeof(in)) == 0, "adaptive_step modified its input", st);
        REQUIRE(a.status == st, "a.status is not the status returned", st);
        args_ok = finite_n(in.q, NQ) && finite_n(in.qd, NQ) && finite_n(in.qdd, NQ) && finite_n(in.q_ref, NQ) &&
                  finite_n(in.qd_ref, NQ) && finite_n(in.qdd_ref, NQ) && dt_ok(dt);
        if (st == SMC_OK) {
            REQUIRE(set_up && args_ok, "SMC_OK from adaptive_step not set up or with invalid arguments", st);
            REQUIRE(in_box(a.theta, &p), "adaptive_step left theta outside [lo, hi]", st);
            REQUIRE(finite_n(tau, NQ) && memcmp(tau, a.tau, sizeof(tau)) == 0, "adaptive_step: tau_out", st);
            for (i = 0; i < NQ; ++i) {
                REQUIRE(!(p.tau_max[i] > 0) || fabs((double)tau[i]) <= (double)p.tau_max[i],
                        "adaptive_step: |tau| above tau_max", st);
            }
        } else {
            REQUIRE(ad_same_but_status(&a, &before), "a failed adaptive_step changed the object", st);
            for (i = 0; i < NQ; ++i) {
                smc_real safe = isfinite(before.tau[i]) ? before.tau[i] : (smc_real)0.0;
                REQUIRE(memcmp(&tau[i], &safe, sizeof(safe)) == 0, "adaptive_step error without the safe torque", st);
            }
        }
    }
}

/* ---------------------------------------------------------------------------------------- */
/* entry point                                                                               */
/* ---------------------------------------------------------------------------------------- */
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static world_t w;
    reader_t r;
    int sel, op, raw, null_arg = -1, k, more, steps;
    if (size < 1) return 0;
    r.p = data + 1;
    r.n = size - 1;
    sel = data[0];
    op = sel & 7;
    raw = !(sel & 0x80);
    if (sel & 0x40) {
        int b = take_byte(&r);
        int nargs = op == 0 ? 3 : (op == 1 || op == 2) ? 5 : op == 3 ? 4 : 2;
        null_arg = (b < 0 ? 0 : b) % nargs;
    }
    if ((sel & 0x38) == 0x10) {
        checked_adaptive(&r, raw, null_arg < 0 ? -1 : null_arg % 3);
        return 0;
    }
#if SMC_MACRO(HAS_ESTIMATOR)
    if ((sel & 0x38) == 0x08) {
        checked_estimator(&r, raw, null_arg < 0 ? -1 : null_arg % 4);
        return 0;
    }
#endif
    world_defaults(&w);
    build_fields(&w);

    if (op == 7) {
        int v;
        take(&r, &v, sizeof(v));
        checked_strings(v);
        checked_strings(sel - 0x80);
        return 0;
    }
    if (raw) {
        switch (op) {
        case 0:  /* setup with raw params, then raw bytes into the controller's state */
            take(&r, &w.params, sizeof(w.params));
            checked_setup(&w, -1, 0);
            take(&r, w.state.z, sizeof(w.state.z));
            take(&r, w.state.s, sizeof(w.state.s));
            take(&r, w.state.tau_sw, sizeof(w.state.tau_sw));
            take(&r, w.state.tau, sizeof(w.state.tau));
            take(&r, &w.input, sizeof(w.input));
            take(&r, &w.dt, sizeof(w.dt));
            checked_step(&w, null_arg);
            break;
        case 1:
        case 2:
            take(&r, &w.plant, sizeof(w.plant));
            take(&r, w.vq, sizeof(w.vq));
            take(&r, w.vqd, sizeof(w.vqd));
            take(&r, w.vx, sizeof(w.vx));
            checked_dynamics(&w, op == 2, null_arg);
            break;
        case 3:
            take(&r, &w.params, sizeof(w.params));
            take(&r, &w.plant, sizeof(w.plant));
            take(&r, &w.sim_in, sizeof(w.sim_in));
            take(&r, &w.dt, sizeof(w.dt));
            take(&r, &w.x, sizeof(w.x));
            k = take_byte(&r);
            checked_sim_step(&w, null_arg, k < 0 || (k & 1) == 0);
            break;
        case 4:  /* the whole ctrl raw: setup must overwrite or keep it as documented */
            take(&r, &w.params, sizeof(w.params));
            take(&r, &w.state, sizeof(w.state));
            w.set_up = 0;
            checked_setup(&w, null_arg, 0);
            if (w.set_up) checked_step(&w, -1);
            break;
        case 5:
            take(&r, &w.params, sizeof(w.params));
            checked_setup(&w, -1, 0);
            for (k = 0; k < MAX_SEQ_STEPS && left(&r); ++k) {
                take(&r, &w.input, sizeof(w.input));
                take(&r, &w.dt, sizeof(w.dt));
                checked_step(&w, k == 0 ? null_arg : -1);
            }
            break;
        default: /* 6 */
            take(&r, &w.params, sizeof(w.params));
            take(&r, &w.plant, sizeof(w.plant));
            take(&r, &w.x, sizeof(w.x));
            for (k = 0; k < MAX_SEQ_STEPS && left(&r); ++k) {
                take(&r, &w.sim_in, sizeof(w.sim_in));
                take(&r, &w.dt, sizeof(w.dt));
                checked_sim_step(&w, k == 0 ? null_arg : -1, 1);
            }
            break;
        }
        return 0;
    }

    /* perturb mode: valid defaults, then records */
    if (op == 5 || op == 6) {
        steps = 0;
        if (op == 5) {
            while ((more = perturb(&r)) == 1) {
            }
            checked_setup(&w, -1, 0);
        }
        do {
            while ((more = perturb(&r)) == 1) {
            }
            if (op == 5 && more == 3) {
                checked_setup(&w, steps == 0 ? null_arg : -1, 1);
                more = 2;
            } else if (op == 5) {
                checked_step(&w, steps == 0 ? null_arg : -1);
            } else {
                checked_sim_step(&w, steps == 0 ? null_arg : -1, steps % 3 != 2);
            }
            ++steps;
        } while (more == 2 && steps < MAX_SEQ_STEPS);
        return 0;
    }
    while (perturb(&r)) {
    }
    switch (op) {
    case 0:  /* the perturbed params reach the controller through update (z kept) */
        checked_setup(&w, -1, 1);
        checked_step(&w, null_arg);
        break;
    case 1: checked_dynamics(&w, 0, null_arg); break;
    case 2: checked_dynamics(&w, 1, null_arg); break;
    case 3: checked_sim_step(&w, null_arg, 1); break;
    default: checked_setup(&w, null_arg, 0); break;
    }
    return 0;
}

#ifdef SMC_FUZZ_MAIN
/* Replay files without libFuzzer (valgrind, debuggers). */
int main(int argc, char **argv)
{
    static uint8_t buf[1 << 16];
    int i;
    for (i = 1; i < argc; ++i) {
        FILE *f = fopen(argv[i], "rb");
        size_t n;
        if (!f) {
            fprintf(stderr, "fuzz_smc: cannot open %s\n", argv[i]);
            return 2;
        }
        n = fread(buf, 1, sizeof(buf), f);
        fclose(f);
        LLVMFuzzerTestOneInput(buf, n);
    }
    return 0;
}
#endif
