/* laws_count_main.c -- the generated super-twisting step (smcN_step, SMC_LAW_STA) and adaptive step
 * (smcN_adaptive_step) beside the hand-written ones of hand_laws.c, n = 2 (docs/laws.md).
 *
 * 2000 calls of each on inputs from an integer LCG (the same on every build), the hand-written
 * and the generated controller fed the same inputs; prints
 *   dev,sta_tau=..,sta_z=..,ad_tau=..,ad_theta=..,tau_scale=..     largest |hand - generated|
 *   instructions,gen_sta=..,hand_sta=..,gen_adaptive=..,hand_adaptive=..   mean per call (target)
 * Build for the target as the firmware (tools/cortexm/laws_count.py) or for the host
 * (cc -std=c99 -DSMC_N=2 -I<generated>/n2 -Iruntime_c laws_count_main.c hand_laws.c <library> -lm).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hand_laws.h"

#if defined(__arm__)
#include "cortexm.h"
#define LC_TARGET 1
#else
#define LC_TARGET 0
#endif

#define LC_CALLS 2000

static unsigned long lcg_next(unsigned long *st)
{
    *st = (*st * 1103515245ul + 12345ul) & 0x7ffffffful;
    return *st;
}

static smc_real lcg_uniform(unsigned long *st, smc_real lo, smc_real hi)
{
    smc_real u = (smc_real)(lcg_next(st) >> 7) * SMC_LIT(4.1723251342773438e-7); /* 2^-24 * ... in [0, 1) */
    return lo + (hi - lo) * (u - SMC_FLOOR(u));
}

static double maxdev(const smc_real *a, const smc_real *b, int n, double acc)
{
    int i;
    for (i = 0; i < n; ++i) {
        double d = fabs((double)a[i] - (double)b[i]);
        if (d > acc) acc = d;
    }
    return acc;
}

int main(void)
{
    SMC_FN(params) p;
    SMC_FN(ctrl) ctl;
    SMC_FN(adaptive_params) ap;
    SMC_FN(adaptive) ad;
    hl_sta hs;
    hl_adaptive ha;
    unsigned long seed = 12345ul;
    double d_sta_tau = 0.0, d_sta_z = 0.0, d_ad_tau = 0.0, d_ad_th = 0.0, scale = 0.0;
    int k, i, st;
#if LC_TARGET
    uint64_t t_gs = 0, t_hs = 0, t_ga = 0, t_ha = 0, overhead = ~(uint64_t)0, cal_ticks, cal_insn;
    double tpi;
#endif
    SMC_FN(params_default)(&p);
    p.law = SMC_LAW_STA;
    for (i = 0; i < 2; ++i) {
        p.c[i] = SMC_LIT(2.0);
        p.kv[i] = SMC_LIT(15.0) + SMC_LIT(10.0) * (smc_real)i;  /* k1 */
        p.w[i] = SMC_LIT(200.0) + SMC_LIT(500.0) * (smc_real)i;  /* k2 */
        p.kp[i] = SMC_LIT(0.0);                                  /* k3 */
    }
    SMC_FN(adaptive_params_default)(&ap);
    st = SMC_FN(setup)(&ctl, &p);
    st |= hl_sta_setup(&hs, &p) << 8;
    st |= SMC_FN(adaptive_setup)(&ad, &p.model, &ap) << 16;
    st |= hl_adaptive_setup(&ha, &p.model, &ap) << 24;
    if (st != 0) {
        printf("error,setup,%x\n", (unsigned)st);
        return 1;
    }
#if LC_TARGET
    cm_ticks_start();
    for (i = 0; i < 64; ++i) {
        uint64_t a = cm_ticks(), b = cm_ticks();
        if (b - a < overhead) overhead = b - a;
    }
    cm_calibrate(1000001u, &cal_ticks, &cal_insn);
    tpi = (double)cal_ticks / (double)cal_insn;
#endif
    for (k = 0; k < LC_CALLS; ++k) {
        SMC_FN(input) in;
        smc_real tg[2], th[2], ag[2], ah[2];
        int s1, s2, s3, s4;
        for (i = 0; i < 2; ++i) {
            in.q[i] = lcg_uniform(&seed, SMC_LIT(-3.0), SMC_LIT(3.0));
            in.qd[i] = lcg_uniform(&seed, SMC_LIT(-2.0), SMC_LIT(2.0));
            in.qdd[i] = lcg_uniform(&seed, SMC_LIT(-5.0), SMC_LIT(5.0));
            in.q_ref[i] = in.q[i] + lcg_uniform(&seed, SMC_LIT(-0.05), SMC_LIT(0.05));
            in.qd_ref[i] = in.qd[i] + lcg_uniform(&seed, SMC_LIT(-0.1), SMC_LIT(0.1));
            in.qdd_ref[i] = lcg_uniform(&seed, SMC_LIT(-5.0), SMC_LIT(5.0));
        }
#if LC_TARGET
        {
            uint64_t t0 = cm_ticks();
            s1 = SMC_FN(step)(&ctl, &in, SMC_LIT(1e-3), tg);
            uint64_t t1 = cm_ticks();
            s2 = hl_sta_step(&hs, &in, SMC_LIT(1e-3), th);
            uint64_t t2 = cm_ticks();
            s3 = SMC_FN(adaptive_step)(&ad, &in, SMC_LIT(1e-3), ag);
            uint64_t t3 = cm_ticks();
            s4 = hl_adaptive_step(&ha, &in, SMC_LIT(1e-3), ah);
            uint64_t t4 = cm_ticks();
            t_gs += t1 - t0 - overhead;
            t_hs += t2 - t1 - overhead;
            t_ga += t3 - t2 - overhead;
            t_ha += t4 - t3 - overhead;
        }
#else
        s1 = SMC_FN(step)(&ctl, &in, SMC_LIT(1e-3), tg);
        s2 = hl_sta_step(&hs, &in, SMC_LIT(1e-3), th);
        s3 = SMC_FN(adaptive_step)(&ad, &in, SMC_LIT(1e-3), ag);
        s4 = hl_adaptive_step(&ha, &in, SMC_LIT(1e-3), ah);
#endif
        if (s1 || s2 || s3 || s4) {
            printf("error,step %d,%d,%d,%d,%d\n", k, s1, s2, s3, s4);
            return 1;
        }
        d_sta_tau = maxdev(tg, th, 2, d_sta_tau);
        d_sta_z = maxdev(ctl.z, hs.z, 2, d_sta_z);
        d_ad_tau = maxdev(ag, ah, 2, d_ad_tau);
        d_ad_th = maxdev(ad.theta, ha.theta, 3, d_ad_th);
        for (i = 0; i < 2; ++i) {
            if (fabs((double)tg[i]) > scale) scale = fabs((double)tg[i]);
            if (fabs((double)ag[i]) > scale) scale = fabs((double)ag[i]);
        }
    }
    printf("dev,sta_tau=%.9g,sta_z=%.9g,ad_tau=%.9g,ad_theta=%.9g,tau_scale=%.9g\n", d_sta_tau, d_sta_z, d_ad_tau,
           d_ad_th, scale);
#if LC_TARGET
    printf("instructions,gen_sta=%.1f,hand_sta=%.1f,gen_adaptive=%.1f,hand_adaptive=%.1f\n",
           (double)t_gs / tpi / LC_CALLS, (double)t_hs / tpi / LC_CALLS, (double)t_ga / tpi / LC_CALLS,
           (double)t_ha / tpi / LC_CALLS);
#endif
    return 0;
}
