/* firmware_main.c -- the paper's closed loop in float, for any generated smcN library, on an
 * emulated Cortex-M4F (QEMU mps2-an386) or, from the same source, on the host.
 *
 * Target (with startup.c, mps2_an386.ld; see the qemu target of the Makefile):
 *   arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -Os -std=c99 \
 *     -DSMC_REAL_FLOAT -DSMC_N=2 -Igenerated/n2 -Iruntime_c -Itools/cortexm/c firmware_main.c startup.c \
 *     <library sources> -T mps2_an386.ld -nostartfiles --specs=rdimon.specs -lm -o fw.elf
 *   qemu-system-arm -M mps2-an386 -icount shift=10 -nographic -monitor none -serial none \
 *     -semihosting-config enable=on,target=native -kernel fw.elf
 * Host float reference:
 *   gcc -std=c99 -O2 -DSMC_REAL_FLOAT -DSMC_N=2 -Igenerated/n2 -Iruntime_c firmware_main.c <library> -lm
 *
 * -std=c99 matters on both: it forbids contracting a*b+c into an FMA, which the M4 has and
 * x86-64 (without -march) does not, so that plain float arithmetic is bit-identical.
 *
 * The case (as runtime_c/smc_sim.c's defaults): q = q' = z = 0 at t = 0, params
 * SMCN_PARAMS_DEFAULT, plant SMCN_PLANT_DEFAULT, q_d,i = 1 + a_i sin(pi t) with
 * a_i = +0.2, -0.2, ..., disturbance d_i = 0.5 sin(pi t), dt = 1e-3, 10 s of RK4 steps
 * (smcN_sim_step, reference and disturbance at t, t + dt/2, t + dt).  Everything is float,
 * the reference included (sinf/cosf of the C library: newlib on the target, glibc on the host).
 *
 * Alongside runs a second controller, smcN_step, fed with the simulated q, q' and a
 * backward-difference acceleration (q'[k] - q'[k-1]) / dt; it does not act on the plant: it
 * exercises and times the embedded entry point on realistic inputs.  A third, the
 * hand-written controller of hand_ctrl.c (closed form at n = 2, recursive Newton-Euler
 * otherwise; set up from the same params), is called right after it on the same inputs and
 * the same z (copied from smcN_step's state before its call), timed the same way, and its
 * outputs compared with smcN_step's (line "hand,..."; bounds in fwtools.compare_hand).
 *
 * Output (stdout), one record per line, comma-separated after a tag:
 *   smcfw,n=N,dt=...,steps=...,every=...,build=cortex-m4f|host
 *   columns,k,t,q1..qn,tau1..taun,step_tau1..step_taun,dq..,z..,step_z..
 *   decisions,k,hash_sim,hash_step,lattice   digest of the sgn(S) decisions since the last row
 *   row,k,t,q..,tau..,step_tau..,dq..,z..,step_z..   every FW_EVERY steps: the state at t and
 *                                       the torques of the step from it (sim_step's; step's)
 *   final,k,t,q..,qd..,z..              the state at t = steps dt
 *   probe,j,tau..,step_tau..,q..,qd..,z..,s..,step_s..   one-step probes (see run_probes)
 *   scale,max_abs_q=..,max_abs_tau=..,max_abs_step_tau=..   over all steps (term sizes)
 *   switching,smcN_sim_step|smcN_step,changes=..,hash=..    digest of the sgn(S_i) changes
 *   hand,setup=..,calls=..,errors=..,<group>_dev=..,<group>_scale=..   hand_step vs smcN_step:
 *       max |difference| and max |smcN_step value| per group: loop_tau (every step),
 *       probe_tau, probe_tau_sw, probe_s, probe_z (z_next; where both took the same sgn(S)
 *       decision), probe_sgn_differ (decisions that differed)
 *   estimator,calls=..,errors=..        smcN_estimate (where compiled in) on the simulated q and the
 *                                       torque of the last step: exercised and timed, not acting
 *   calibration,... / instructions: ... / stack: ...   target only (instructions, NOT cycles)
 *   done,status=0
 * Numbers are printed with %.9g (enough to round-trip a float; %.17g in a host double build,
 * which is allowed for comparison).  Exit status 0 on success,
 * 3 when a library call fails (a line "error,..." says which).
 */
#include <stdio.h>
#include <string.h>

#include "smc_n.h"
#include "hand_ctrl.h"

#if defined(__arm__) && defined(__ARM_ARCH_7EM__) && !defined(FW_HOST)
#define FW_TARGET 1
#include "cortexm.h"
#ifndef SMC_REAL_FLOAT
#error "the Cortex-M4F build is float: compile with -DSMC_REAL_FLOAT"
#endif
#else
#define FW_TARGET 0
#endif

#ifdef SMC_REAL_FLOAT
#define FW_FMT "%.9g" /* round-trips a float */
#else
#define FW_FMT "%.17g" /* host double build, for comparison only */
#endif

#ifndef FW_STEPS
#define FW_STEPS 10000L /* 10 s at dt = 1e-3 */
#endif
#ifndef FW_EVERY
#define FW_EVERY 100L /* print every FW_EVERY-th step */
#endif
#ifndef FW_STACK_EVERY
#define FW_STACK_EVERY 1000L /* stack-painting measurement every FW_STACK_EVERY-th step */
#endif

#define NQ SMC_N

typedef SMC_FN(params) params_t;
typedef SMC_FN(chain) chain_t;
typedef SMC_FN(ctrl) state_t;
typedef SMC_FN(input) input_t;
typedef SMC_FN(reference) reference_t;
typedef SMC_FN(sim_state) sim_state_t;
typedef SMC_FN(sim_input) sim_input_t;
typedef SMC_FN(sim_output) sim_output_t;

static const smc_real fw_dt = SMC_LIT(1e-3);
static const smc_real fw_omega = SMC_LIT(3.14159265358979323846); /* reference and disturbance */

static void reference_at(smc_real t, reference_t *r, smc_real d[NQ])
{
    smc_real sw = SMC_SIN(fw_omega * t), cw = SMC_COS(fw_omega * t);
    int i;
    for (i = 0; i < NQ; ++i) {
        smc_real a = (i % 2 == 0) ? SMC_LIT(0.2) : SMC_LIT(-0.2);
        r->q[i] = SMC_LIT(1.0) + a * sw;
        r->qd[i] = a * fw_omega * cw;
        r->qdd[i] = -a * fw_omega * fw_omega * sw;
        d[i] = SMC_LIT(0.5) * sw;
    }
}

static void print_vec(const smc_real *v)
{
    int i;
    for (i = 0; i < NQ; ++i) {
        printf("," FW_FMT, (double)v[i]);
    }
}

/* Record of the switching instants: the steps k at which sgn(S_i) changes (of the S that
 * the calls return), as a count and a 32-bit FNV-1a hash of (k, i, sign).  Equal on host and target means both took the same
 * discrete decisions, so their differences are rounding only. */
typedef struct {
    int last[NQ];
    unsigned long changes;
    unsigned long hash;
} sign_log;

static int sgn_of(smc_real v)
{
    return v > SMC_LIT(0.0) ? 1 : (v < SMC_LIT(0.0) ? -1 : 0);
}

static void sign_log_add(sign_log *g, long k, const smc_real s[NQ])
{
    int i;
    for (i = 0; i < NQ; ++i) {
        int sg = sgn_of(s[i]);
        if (k == 0 || sg != g->last[i]) {
            unsigned long v[3];
            int j;
            v[0] = (unsigned long)k;
            v[1] = (unsigned long)i;
            v[2] = (unsigned long)(sg + 1);
            for (j = 0; j < 3; ++j) {
                g->hash = ((g->hash ^ (v[j] & 0xFFFFFFFFul)) * 16777619ul) & 0xFFFFFFFFul;
            }
            if (k > 0) g->changes += 1;
            g->last[i] = sg;
        }
    }
}

/* The discrete decisions themselves.  With the default law (dsmc, Lyapunov reading) z' =
 * sgn(S) W, so one step moves z_i by m W_i dt / d with an integer m: d = 6 for smcN_sim_step
 * (RK4 weights 1, 2, 2, 1; sgn(S) at every stage) and d = 1 for smcN_step (forward Euler).
 * m is recovered by rounding and hashed per window of steps between printed rows; two builds
 * that agree at a row to rounding and have equal hashes for the next window took the same
 * decisions at every stage in between, so they still agree to rounding at the next row.
 * "lattice" turns 0 when an increment is not such a multiple (another law or reading): the
 * digest then says nothing and the comparison must not rely on it. */
typedef struct {
    unsigned long hash;
    int lattice;
} decisions;

static void decisions_add(decisions *g, long k, const smc_real z0[NQ], const smc_real z1[NQ],
                          const smc_real w[NQ], smc_real d)
{
    int i;
    for (i = 0; i < NQ; ++i) {
        smc_real m, mr;
        unsigned long v[3];
        int j;
        if (!(w[i] > SMC_LIT(0.0))) continue;
        m = (z1[i] - z0[i]) * d / (w[i] * fw_dt);
        mr = SMC_FLOOR(m + SMC_LIT(0.5));
        if (!(SMC_FABS(m - mr) < SMC_LIT(0.05))) g->lattice = 0;
        v[0] = (unsigned long)k;
        v[1] = (unsigned long)i;
        v[2] = (unsigned long)(long)(mr + SMC_LIT(64.0));
        for (j = 0; j < 3; ++j) {
            g->hash = ((g->hash ^ (v[j] & 0xFFFFFFFFul)) * 16777619ul) & 0xFFFFFFFFul;
        }
    }
}

static void max_abs(smc_real *m, const smc_real *v)
{
    int i;
    for (i = 0; i < NQ; ++i) {
        smc_real a = SMC_FABS(v[i]);
        if (a > *m) *m = a;
    }
}

/* ---- probes: one-step evaluations at states that do not depend on the platform ----
 * A closed loop with sgn(S) amplifies 1-ulp differences once a zero crossing of S is decided
 * differently; these probes compare the library's arithmetic itself.  Their inputs come from
 * an integer LCG mapped to floats by exact operations, so they are bit-identical everywhere. */
#ifndef FW_PROBES
#define FW_PROBES 100
#endif

static unsigned long lcg_next(unsigned long *st)
{
    *st = (*st * 1664525ul + 1013904223ul) & 0xFFFFFFFFul;
    return *st;
}

/* uniform in [lo, hi): 24 random bits, exact in float */
static smc_real lcg_uniform(unsigned long *st, smc_real lo, smc_real hi)
{
    smc_real u = (smc_real)(lcg_next(st) >> 8) * SMC_LIT(5.9604644775390625e-8); /* 2^-24 */
    return lo + (hi - lo) * u;
}

/* hand_step vs smcN_step: largest |difference| and largest |smcN_step value| of each group */
typedef struct {
    smc_real loop_tau_dev, loop_tau_scale, tau_dev, tau_scale, sw_dev, sw_scale, s_dev, s_scale, z_dev, z_scale;
    long calls, errors, sgn_differ;
    int setup;
} hand_cmp;

static void dev_add(smc_real *dev, smc_real *scale, const smc_real *hand, const smc_real *gen)
{
    int i;
    for (i = 0; i < NQ; ++i) {
        smc_real d = SMC_FABS(hand[i] - gen[i]);
        if (!(d <= *dev)) *dev = d;   /* a NaN sticks */
        if (SMC_FABS(gen[i]) > *scale) *scale = SMC_FABS(gen[i]);
    }
}

static int run_probes(const params_t *params, const chain_t *plant, hand_cmp *hc)
{
    unsigned long seed = 12345ul;
    int j, i, r, st;
    for (j = 0; j < FW_PROBES; ++j) {
        sim_state_t x;
        sim_input_t in;
        sim_output_t o;
        state_t ctl;
        input_t ci;
        smc_real tau_step[NQ];
        for (i = 0; i < NQ; ++i) {
            x.q[i] = lcg_uniform(&seed, SMC_LIT(-3.0), SMC_LIT(3.0));
            x.qd[i] = lcg_uniform(&seed, SMC_LIT(-2.0), SMC_LIT(2.0));
            x.z[i] = lcg_uniform(&seed, SMC_LIT(-1.0), SMC_LIT(1.0));
            for (r = 0; r < 3; ++r) {
                in.ref[r].q[i] = lcg_uniform(&seed, SMC_LIT(-3.0), SMC_LIT(3.0));
                in.ref[r].qd[i] = lcg_uniform(&seed, SMC_LIT(-2.0), SMC_LIT(2.0));
                in.ref[r].qdd[i] = lcg_uniform(&seed, SMC_LIT(-5.0), SMC_LIT(5.0));
                in.d[r][i] = lcg_uniform(&seed, SMC_LIT(-1.0), SMC_LIT(1.0));
            }
            ci.q[i] = x.q[i];
            ci.qd[i] = x.qd[i];
            ci.qdd[i] = lcg_uniform(&seed, SMC_LIT(-5.0), SMC_LIT(5.0));
            ci.q_ref[i] = in.ref[0].q[i];
            ci.qd_ref[i] = in.ref[0].qd[i];
            ci.qdd_ref[i] = in.ref[0].qdd[i];
        }
        st = SMC_FN(setup)(&ctl, params);
        if (st == SMC_OK) {
            memcpy(ctl.z, x.z, sizeof(ctl.z));
            st = SMC_FN(step)(&ctl, &ci, fw_dt, tau_step);
        }
        if (st != SMC_OK) {
            printf("error,probe %d,%s,status=%d,%s\n", j, SMC_NAME(step), st, smc_status_str(st));
            return 3;
        }
        if (hc->setup == HAND_OK) {
            hand_ctrl h;
            smc_real tau_hand[NQ];
            if (hand_setup(&h, params) != HAND_OK) {
                hc->errors += 1;
            } else {
                memcpy(h.z, x.z, sizeof(h.z));
                if (hand_step(&h, &ci, fw_dt, tau_hand) != HAND_OK) {
                    hc->errors += 1;
                } else {
                    dev_add(&hc->tau_dev, &hc->tau_scale, tau_hand, tau_step);
                    dev_add(&hc->sw_dev, &hc->sw_scale, h.tau_sw, ctl.tau_sw);
                    dev_add(&hc->s_dev, &hc->s_scale, h.s, ctl.s);
                    for (i = 0; i < NQ; ++i) {
                        if (sgn_of(h.s[i]) != sgn_of(ctl.s[i])) {
                            hc->sgn_differ += 1;
                            h.z[i] = ctl.z[i];   /* z_next compared only where the decision agreed */
                        }
                    }
                    dev_add(&hc->z_dev, &hc->z_scale, h.z, ctl.z);
                }
            }
        }
        st = SMC_FN(sim_step)(params, plant, &in, fw_dt, &x, &o);
        if (st != SMC_OK) {
            printf("error,probe %d,%s,status=%d,%s\n", j, SMC_NAME(sim_step), st, smc_status_str(st));
            return 3;
        }
        printf("probe,%d", j);
        print_vec(o.tau);
        print_vec(tau_step);
        print_vec(x.q);
        print_vec(x.qd);
        print_vec(x.z);
        print_vec(o.s);
        print_vec(ctl.s);
        printf("\n");
    }
    return 0;
}

#if FW_TARGET
/* ---- instruction counting (SysTick under -icount) and stack painting, target only ---- */
typedef struct {
    uint64_t min, max, sum;
    long calls;
} fw_count;

static void count_add(fw_count *c, uint64_t v)
{
    if (c->calls == 0 || v < c->min) c->min = v;
    if (c->calls == 0 || v > c->max) c->max = v;
    c->sum += v;
    c->calls += 1;
}

static uint64_t sub_floor(uint64_t a, uint64_t b)
{
    return a > b ? a - b : 0u;
}

static void print_count(const char *name, const fw_count *c, double ticks_per_insn)
{
    printf(" %s min=%.0f mean=%.1f max=%.0f calls=%ld;", name, (double)c->min / ticks_per_insn,
           (double)c->sum / (double)c->calls / ticks_per_insn, (double)c->max / ticks_per_insn, c->calls);
}

#define FW_PAINT_WORD 0xC5A5C5A5u
#define FW_PAINT_BYTES 65536u

/* Paint [sp - FW_PAINT_BYTES, sp) below the caller's stack pointer: a macro, not a function,
 * so that no frame of its own sits in the painted area.  Interrupts must be off (an exception
 * frame would be pushed there). */
#define FW_PAINT(lo, hi)                                                                   \
    do {                                                                                   \
        volatile uint32_t *p_;                                                             \
        for (p_ = (lo); p_ < (hi); ++p_) *p_ = FW_PAINT_WORD;                              \
    } while (0)

/* Bytes used below hi: from the lowest word that no longer holds the paint. */
static uint32_t painted_used(const volatile uint32_t *lo, const volatile uint32_t *hi)
{
    const volatile uint32_t *p = lo;
    while (p < hi && *p == FW_PAINT_WORD) ++p;
    return (uint32_t)((uintptr_t)hi - (uintptr_t)p);
}
#endif

#if FW_TARGET
/* ---- cost campaign: instructions per call of setup, step (each law and reading), the
 * dynamics functions, over inputs that take every branch (target only) ----
 * For each law: setup and FW_COST_STEPS steps in four variants -- no limits; torque limit
 * tau_max small enough to saturate; anti-windup bound z_max small enough to clip z, with a
 * large tracking error; the torque limit with freeze_on_saturation -- from LCG inputs, then the
 * error paths (NULL, dt = 0, a NaN measurement), which must return their status.  Printed as
 *   cost,<function>,<case>,min=..,mean=..,max=..,calls=..
 *   branches,<law>,saturated=..,clipped=..,frozen=..      (joint-steps that took each branch;
 *   clipped and frozen concern z, which only the dynamic sliding mode has)
 * where the counts are instructions (SysTick under -icount), not cycles. */
#define FW_COST_STEPS 25

static uint32_t fw_cost_lcg = 12345u;

static smc_real fw_cost_rand(smc_real lo, smc_real hi)
{
    fw_cost_lcg = fw_cost_lcg * 1664525u + 1013904223u;
    return lo + (hi - lo) * (smc_real)(fw_cost_lcg >> 8) * SMC_LIT(5.9604645e-08); /* 2^-24 */
}

static void print_cost(const char *fn, const char *what, const fw_count *c, double tpi)
{
    if (c->calls == 0) {
        printf("cost,%s,%s,calls=0\n", fn, what);
        return;
    }
    printf("cost,%s,%s,min=%.0f,mean=%.1f,max=%.0f,calls=%ld\n", fn, what, (double)c->min / tpi,
           (double)c->sum / (double)c->calls / tpi, (double)c->max / tpi, c->calls);
}

static void fw_cost_input(input_t *in, smc_real err)
{
    int i;
    for (i = 0; i < NQ; ++i) {
        in->q[i] = fw_cost_rand(SMC_LIT(-3.0), SMC_LIT(3.0));
        in->qd[i] = fw_cost_rand(SMC_LIT(-2.0), SMC_LIT(2.0));
        in->qdd[i] = fw_cost_rand(SMC_LIT(-5.0), SMC_LIT(5.0));
        in->q_ref[i] = in->q[i] + err * fw_cost_rand(SMC_LIT(-1.0), SMC_LIT(1.0));
        in->qd_ref[i] = fw_cost_rand(SMC_LIT(-2.0), SMC_LIT(2.0));
        in->qdd_ref[i] = fw_cost_rand(SMC_LIT(-5.0), SMC_LIT(5.0));
    }
}

static int run_costs(uint64_t overhead, double tpi)
{
    static const int laws[] = {SMC_LAW_DSMC, SMC_LAW_DSMC, SMC_LAW_DSMC, SMC_LAW_SMC_SGN, SMC_LAW_SMC_SAT,
                               SMC_LAW_SMC_TANH, SMC_LAW_CT};
    static const int readings[] = {SMC_SWITCHING_LYAPUNOV, SMC_SWITCHING_PAPER_LITERAL, SMC_SWITCHING_STEP3,
                                   SMC_SWITCHING_LYAPUNOV, SMC_SWITCHING_LYAPUNOV, SMC_SWITCHING_LYAPUNOV,
                                   SMC_SWITCHING_LYAPUNOV};
    fw_count c_fd = {0u, 0u, 0u, 0L}, c_id = {0u, 0u, 0u, 0L};
    chain_t plant = SMC_MACRO(PLANT_DEFAULT);
    smc_real dt = SMC_LIT(1e-3);
    unsigned li;
    int i, j, v, st;
    for (li = 0; li < sizeof(laws) / sizeof(laws[0]); ++li) {
        fw_count c_setup = {0u, 0u, 0u, 0L}, c_step = {0u, 0u, 0u, 0L}, c_err = {0u, 0u, 0u, 0L};
        long saturated = 0, clipped = 0, frozen = 0;
        char name[48];
        params_t p = SMC_MACRO(PARAMS_DEFAULT);
        state_t ctl;
        input_t in;
        smc_real tau[NQ];
        uint64_t t0, t1;
        p.law = laws[li];
        p.switching = readings[li];
        snprintf(name, sizeof(name), "%s%s%s", smc_law_str(p.law), p.law == SMC_LAW_DSMC ? "/" : "",
                 p.law == SMC_LAW_DSMC ? smc_switching_str(p.switching) : "");
        for (v = 0; v < 4; ++v) {
            for (i = 0; i < NQ; ++i) {
                p.tau_max[i] = (v == 1 || v == 3) ? SMC_LIT(0.5) : SMC_LIT(0.0);
                p.z_max[i] = v == 2 ? SMC_LIT(0.01) : SMC_LIT(0.0);
                p.w[i] = v == 2 ? SMC_LIT(50.0) : SMC_LIT(2.0);
            }
            p.freeze_on_saturation = v == 3;
            t0 = cm_ticks();
            st = SMC_FN(setup)(&ctl, &p);
            t1 = cm_ticks();
            if (st != SMC_OK) {
                printf("cost,%s,%s,status=%d,%s\n", SMC_NAME(setup), name, st, smc_status_str(st));
                break;
            }
            count_add(&c_setup, sub_floor(t1 - t0, overhead));
            for (j = 0; j < FW_COST_STEPS; ++j) {
                smc_real z0[NQ];
                memcpy(z0, ctl.z, sizeof(z0));
                fw_cost_input(&in, v == 2 ? SMC_LIT(3.0) : SMC_LIT(0.3));
                t0 = cm_ticks();
                st = SMC_FN(step)(&ctl, &in, dt, tau);
                t1 = cm_ticks();
                if (st != SMC_OK) {
                    printf("error,cost %s %s variant %d,status=%d,%s\n", SMC_NAME(step), name, v, st,
                           smc_status_str(st));
                    return 3;
                }
                count_add(&c_step, sub_floor(t1 - t0, overhead));
                for (i = 0; i < NQ; ++i) {
                    saturated += ctl.tau_unsat[i] != ctl.tau[i];
                    clipped += p.z_max[i] > SMC_LIT(0.0) && SMC_FABS(ctl.z[i]) >= p.z_max[i];
                }
                if (v == 3) {
                    int held = 1, sat = 0;
                    for (i = 0; i < NQ; ++i) {
                        held &= ctl.z[i] == z0[i];
                        sat |= ctl.tau_unsat[i] != ctl.tau[i];
                    }
                    frozen += held && sat;
                }
            }
        }
        if (c_setup.calls == 0) {
            continue;
        }
        /* the error paths: each must be refused with its status */
        {
            static const int expect[3] = {SMC_E_NULL, SMC_E_DT, SMC_E_INPUT};
            int got[3];
            fw_cost_input(&in, SMC_LIT(0.3));
            t0 = cm_ticks();
            got[0] = SMC_FN(step)(&ctl, NULL, dt, tau);
            t1 = cm_ticks();
            count_add(&c_err, sub_floor(t1 - t0, overhead));
            t0 = cm_ticks();
            got[1] = SMC_FN(step)(&ctl, &in, SMC_LIT(0.0), tau);
            t1 = cm_ticks();
            count_add(&c_err, sub_floor(t1 - t0, overhead));
            in.q[NQ - 1] = (smc_real)NAN;
            t0 = cm_ticks();
            got[2] = SMC_FN(step)(&ctl, &in, dt, tau);
            t1 = cm_ticks();
            count_add(&c_err, sub_floor(t1 - t0, overhead));
            for (i = 0; i < 3; ++i) {
                if (got[i] != expect[i]) {
                    printf("error,cost %s %s error path %d,status=%d (expected %d)\n", SMC_NAME(step), name, i,
                           got[i], expect[i]);
                    return 3;
                }
            }
        }
        print_cost(SMC_NAME(setup), name, &c_setup, tpi);
        print_cost(SMC_NAME(step), name, &c_step, tpi);
        {
            char ename[64];
            snprintf(ename, sizeof(ename), "%s errors", name);
            print_cost(SMC_NAME(step), ename, &c_err, tpi);
        }
        printf("branches,%s,steps=%ld,saturated=%ld,clipped=%ld,frozen=%ld\n", name, c_step.calls, saturated,
               clipped, frozen);
    }
    for (j = 0; j < 4 * FW_COST_STEPS; ++j) {
        smc_real q[NQ], qd[NQ], u[NQ], out[NQ];
        uint64_t t0, t1;
        for (i = 0; i < NQ; ++i) {
            q[i] = fw_cost_rand(SMC_LIT(-3.0), SMC_LIT(3.0));
            qd[i] = fw_cost_rand(SMC_LIT(-2.0), SMC_LIT(2.0));
            u[i] = fw_cost_rand(SMC_LIT(-10.0), SMC_LIT(10.0));
        }
        t0 = cm_ticks();
        st = SMC_FN(forward_dynamics)(&plant, q, qd, u, out);
        t1 = cm_ticks();
        if (st != SMC_OK) {
            printf("error,cost %s,status=%d\n", SMC_NAME(forward_dynamics), st);
            return 3;
        }
        count_add(&c_fd, sub_floor(t1 - t0, overhead));
        t0 = cm_ticks();
        st = SMC_FN(inverse_dynamics)(&plant, q, qd, u, out);
        t1 = cm_ticks();
        if (st != SMC_OK) {
            printf("error,cost %s,status=%d\n", SMC_NAME(inverse_dynamics), st);
            return 3;
        }
        count_add(&c_id, sub_floor(t1 - t0, overhead));
    }
    print_cost(SMC_NAME(forward_dynamics), "plant", &c_fd, tpi);
    print_cost(SMC_NAME(inverse_dynamics), "plant", &c_id, tpi);
    return 0;
}
#endif

int main(void)
{
    params_t params = SMC_MACRO(PARAMS_DEFAULT);
    chain_t plant = SMC_MACRO(PLANT_DEFAULT);
    state_t ctl;
    hand_ctrl hand;
    hand_cmp hc;
    sim_state_t x;
    smc_real qd_prev[NQ];
    sign_log sig_sim, sig_step;
    decisions dec_sim = {2166136261ul, 1}, dec_step = {2166136261ul, 1};
    smc_real m_q = SMC_LIT(0.0), m_tau = SMC_LIT(0.0), m_step = SMC_LIT(0.0);
    long k;
    int i, st;
#if SMC_MACRO(HAS_ESTIMATOR)
    SMC_FN(estimator) est;
    SMC_FN(estimator_params) est_params = SMC_MACRO(ESTIMATOR_PARAMS_DEFAULT);
    smc_real tau_prev[NQ];
    long est_calls = 0, est_errors = 0;
#endif
#if FW_TARGET
    fw_count c_est = {0u, 0u, 0u, 0L};
    fw_count c_sim = {0u, 0u, 0u, 0L}, c_step = {0u, 0u, 0u, 0L}, c_hand = {0u, 0u, 0u, 0L};
    uint64_t overhead = ~(uint64_t)0, cal_ticks, cal_insn;
    uint32_t stack_sim = 0u, stack_step = 0u, used;
    long stack_calls = 0;
    volatile uint32_t *paint_lo, *paint_hi;
    uintptr_t sp;
    double ticks_per_insn;
#endif

    memset(&x, 0, sizeof(x));
    memset(qd_prev, 0, sizeof(qd_prev));
    memset(&sig_sim, 0, sizeof(sig_sim));
    memset(&sig_step, 0, sizeof(sig_step));
    sig_sim.hash = sig_step.hash = 2166136261ul;
    memset(&hc, 0, sizeof(hc));
    hc.setup = hand_setup(&hand, &params);   /* not HAND_OK: the hand-written step is skipped */
    st = SMC_FN(setup)(&ctl, &params);
    if (st != SMC_OK) {
        printf("error,%s,status=%d,%s\n", SMC_NAME(setup), st, smc_status_str(st));
        return 3;
    }
#if SMC_MACRO(HAS_ESTIMATOR)
    memset(tau_prev, 0, sizeof(tau_prev));
    st = SMC_FN(estimator_setup)(&est, &est_params);
    if (st != SMC_OK) {
        printf("error,%s,status=%d,%s\n", SMC_NAME(estimator_setup), st, smc_status_str(st));
        return 3;
    }
#endif
    printf("smcfw,n=%d,dt=%.9g,steps=%ld,every=%ld,build=%s\n", NQ, (double)fw_dt, (long)FW_STEPS,
           (long)FW_EVERY, FW_TARGET ? "cortex-m4f" : "host");
    printf("columns,k,t");
    for (i = 1; i <= NQ; ++i) printf(",q%d", i);
    for (i = 1; i <= NQ; ++i) printf(",tau%d", i);
    for (i = 1; i <= NQ; ++i) printf(",step_tau%d", i);
    for (i = 1; i <= NQ; ++i) printf(",dq%d", i);
    for (i = 1; i <= NQ; ++i) printf(",z%d", i);
    for (i = 1; i <= NQ; ++i) printf(",step_z%d", i);
    printf("\n");

#if FW_TARGET
    cm_ticks_start();
    for (i = 0; i < 64; ++i) { /* cost of the measurement itself: back-to-back reads */
        uint64_t a = cm_ticks(), b = cm_ticks();
        if (b - a < overhead) overhead = b - a;
    }
    cm_calibrate(1000001u, &cal_ticks, &cal_insn);
    ticks_per_insn = (double)cal_ticks / (double)cal_insn;
    printf("calibration,ticks=%.0f,instructions=%.0f,ticks_per_instruction=%.6g,overhead_ticks=%.0f\n",
           (double)cal_ticks, (double)cal_insn, ticks_per_insn, (double)overhead);
#endif

    for (k = 0; k <= FW_STEPS; ++k) {
        smc_real t = (smc_real)k * fw_dt;
        sim_input_t in;
        sim_output_t o;
        input_t ci;
        smc_real tau_step[NQ], tau_hand[NQ];
        sim_state_t x0 = x;
        smc_real z_step0[NQ];
        int j;
#if FW_TARGET
        int measure_stack = (k % FW_STACK_EVERY) == 0;
        uint64_t t0, t1, t2, t3;
#endif
        for (j = 0; j < 3; ++j) {
            reference_at(t + SMC_LIT(0.5) * fw_dt * (smc_real)j, &in.ref[j], in.d[j]);
        }
        memcpy(ci.q, x0.q, sizeof(ci.q));
        memcpy(ci.qd, x0.qd, sizeof(ci.qd));
        for (i = 0; i < NQ; ++i) {
            ci.qdd[i] = k > 0 ? (x0.qd[i] - qd_prev[i]) / fw_dt : SMC_LIT(0.0);
        }
        memcpy(ci.q_ref, in.ref[0].q, sizeof(ci.q_ref));
        memcpy(ci.qd_ref, in.ref[0].qd, sizeof(ci.qd_ref));
        memcpy(ci.qdd_ref, in.ref[0].qdd, sizeof(ci.qdd_ref));
        memcpy(qd_prev, x0.qd, sizeof(qd_prev));
        memcpy(z_step0, ctl.z, sizeof(z_step0));

#if FW_TARGET
        if (measure_stack) {
            cm_irq_off();
            sp = cm_sp();
            paint_hi = (volatile uint32_t *)sp;
            paint_lo = (volatile uint32_t *)(sp - FW_PAINT_BYTES);
            if ((uintptr_t)paint_lo < (uintptr_t)&_stack_limit) {
                printf("error,stack reserve too small for the paint\n");
                return 3;
            }
            FW_PAINT(paint_lo, paint_hi);
            st = SMC_FN(sim_step)(&params, &plant, &in, fw_dt, &x, &o);
            used = painted_used(paint_lo, paint_hi);
            if (used > stack_sim) stack_sim = used;
            if (st == SMC_OK) {
                FW_PAINT(paint_lo, paint_hi);
                st = SMC_FN(step)(&ctl, &ci, fw_dt, tau_step);
                used = painted_used(paint_lo, paint_hi);
                if (used > stack_step) stack_step = used;
                st = st != SMC_OK ? -st : SMC_OK;
            }
            cm_irq_on();
            stack_calls += 1;
        } else {
            t0 = cm_ticks();
            st = SMC_FN(sim_step)(&params, &plant, &in, fw_dt, &x, &o);
            t1 = cm_ticks();
            if (st == SMC_OK) {
                st = SMC_FN(step)(&ctl, &ci, fw_dt, tau_step);
                t2 = cm_ticks();
                st = st != SMC_OK ? -st : SMC_OK;
                count_add(&c_sim, sub_floor(t1 - t0, overhead));
                count_add(&c_step, sub_floor(t2 - t1, overhead));
            }
        }
#else
        st = SMC_FN(sim_step)(&params, &plant, &in, fw_dt, &x, &o);
        if (st == SMC_OK) {
            st = SMC_FN(step)(&ctl, &ci, fw_dt, tau_step);
            st = st != SMC_OK ? -st : SMC_OK;
        }
#endif
        if (st != SMC_OK) {
            printf("error,%s,k=%ld,t=%.9g,status=%d,%s\n", st > 0 ? SMC_NAME(sim_step) : SMC_NAME(step), k,
                   (double)t, st > 0 ? st : -st, smc_status_str(st > 0 ? st : -st));
            return 3;
        }
#if SMC_MACRO(HAS_ESTIMATOR)
        {   /* the estimator on the simulated angles and the torque held over the last step */
            input_t ce;
            int est_st;
#if FW_TARGET
            uint64_t t4 = cm_ticks(), t5;
            est_st = SMC_FN(estimate)(&est, x0.q, tau_prev, fw_dt, &ce);
            t5 = cm_ticks();
            if (!measure_stack && est_st == SMC_OK) count_add(&c_est, sub_floor(t5 - t4, overhead));
#else
            est_st = SMC_FN(estimate)(&est, x0.q, tau_prev, fw_dt, &ce);
#endif
            est_calls += 1;
            if (est_st != SMC_OK) est_errors += 1;
            memcpy(tau_prev, o.tau, sizeof(tau_prev));
        }
#endif
        if (hc.setup == HAND_OK) {   /* the same inputs and z as smcN_step's call */
            int hst;
            memcpy(hand.z, z_step0, sizeof(hand.z));
#if FW_TARGET
            t2 = cm_ticks();
            hst = hand_step(&hand, &ci, fw_dt, tau_hand);
            t3 = cm_ticks();
            if (!measure_stack) count_add(&c_hand, sub_floor(t3 - t2, overhead));
#else
            hst = hand_step(&hand, &ci, fw_dt, tau_hand);
#endif
            hc.calls += 1;
            if (hst != HAND_OK) {
                hc.errors += 1;
            } else {
                dev_add(&hc.loop_tau_dev, &hc.loop_tau_scale, tau_hand, tau_step);
            }
        }
        sign_log_add(&sig_sim, k, o.s);
        sign_log_add(&sig_step, k, ctl.s);
        max_abs(&m_q, x0.q);
        max_abs(&m_tau, o.tau);
        max_abs(&m_step, tau_step);
        if (k % FW_EVERY == 0) {
            /* decisions of the steps since the previous row (k - FW_EVERY <= step < k) */
            printf("decisions,%ld,%08lx,%08lx,%d\n", k, dec_sim.hash, dec_step.hash,
                   dec_sim.lattice && dec_step.lattice);
            dec_sim.hash = dec_step.hash = 2166136261ul;
            dec_sim.lattice = dec_step.lattice = 1;
            printf("row,%ld," FW_FMT, k, (double)t);
            print_vec(x0.q);
            print_vec(o.tau);
            print_vec(tau_step);
            print_vec(x0.qd);
            print_vec(x0.z);
            print_vec(z_step0);
            printf("\n");
        }
        decisions_add(&dec_sim, k, x0.z, x.z, params.w, SMC_LIT(6.0));
        decisions_add(&dec_step, k, z_step0, ctl.z, params.w, SMC_LIT(1.0));
        if (k == FW_STEPS) { /* the last call only supplies the outputs at the final state */
            printf("final,%ld," FW_FMT, k, (double)t);
            print_vec(x0.q);
            print_vec(x0.qd);
            print_vec(x0.z);
            printf("\n");
        }
    }
    st = run_probes(&params, &plant, &hc);
    if (st != 0) {
        return st;
    }
    /* over every step, not just the printed rows: the size of the terms, for tolerances */
    printf("scale,max_abs_q=" FW_FMT ",max_abs_tau=" FW_FMT ",max_abs_step_tau=" FW_FMT "\n", (double)m_q,
           (double)m_tau, (double)m_step);
    printf("switching,%s,changes=%lu,hash=%08lx\n", SMC_NAME(sim_step), sig_sim.changes, sig_sim.hash);
    printf("switching,%s,changes=%lu,hash=%08lx\n", SMC_NAME(step), sig_step.changes, sig_step.hash);
    printf("hand,setup=%d,calls=%ld,errors=%ld,loop_tau_dev=" FW_FMT ",loop_tau_scale=" FW_FMT
           ",probe_tau_dev=" FW_FMT ",probe_tau_scale=" FW_FMT ",probe_tau_sw_dev=" FW_FMT
           ",probe_tau_sw_scale=" FW_FMT ",probe_s_dev=" FW_FMT ",probe_s_scale=" FW_FMT
           ",probe_z_dev=" FW_FMT ",probe_z_scale=" FW_FMT ",probe_sgn_differ=%ld\n",
           hc.setup, hc.calls, hc.errors, (double)hc.loop_tau_dev, (double)hc.loop_tau_scale, (double)hc.tau_dev,
           (double)hc.tau_scale, (double)hc.sw_dev, (double)hc.sw_scale, (double)hc.s_dev, (double)hc.s_scale,
           (double)hc.z_dev, (double)hc.z_scale, hc.sgn_differ);
#if SMC_MACRO(HAS_ESTIMATOR)
    printf("estimator,calls=%ld,errors=%ld\n", est_calls, est_errors);
#endif
#if FW_TARGET
    printf("instructions: per call, SysTick under -icount shift=10, instructions not cycles:");
    print_count(SMC_NAME(step), &c_step, ticks_per_insn);
#if SMC_MACRO(HAS_ESTIMATOR)
    print_count(SMC_NAME(estimate), &c_est, ticks_per_insn);
#endif
    print_count(SMC_NAME(sim_step), &c_sim, ticks_per_insn);
    if (c_hand.calls > 0) print_count("hand_step", &c_hand, ticks_per_insn);
    printf("\n");
    printf("stack: painted, max over %ld calls each: %s bytes=%lu; %s bytes=%lu\n", stack_calls, SMC_NAME(step),
           (unsigned long)stack_step, SMC_NAME(sim_step), (unsigned long)stack_sim);
    st = run_costs(overhead, ticks_per_insn);
    if (st != 0) {
        return st;
    }
#else
    printf("instructions: n/a (host build)\n");
#endif
    printf("done,status=0\n");
    return 0;
}
