/* size_main.c -- the smallest firmware that uses the generated controller, for `make size`.
 *
 *   arm-none-eabi-gcc <ARM flags> -DSMC_N=2 [-DSIZE_WITH_SIM] -Igenerated/n2 -Iruntime_c size_main.c \
 *       <library sources> --specs=nosys.specs -Wl,--gc-sections -lm -o size.elf
 *
 * Calls smcN_setup and smcN_step (what a controller firmware needs) and, with SIZE_WITH_SIM,
 * also smcN_sim_step (software-in-the-loop on the target); the linker keeps only what these
 * reach, so the two builds show what the controller costs and what the simulator adds.  With
 * SIZE_HAND it calls the hand-written hand_setup + hand_step (hand_ctrl.c, linked instead of
 * the library; only the generated header's types are used) for the comparison.  With
 * SIZE_WITH_ESTIMATOR it also calls smcN_estimator_setup + smcN_estimate (encoder-only
 * sensing: what the estimator adds to the controller).  It is
 * linked, never run: the inputs are volatile so nothing is folded away.
 */
#include "smc_n.h"
#ifdef SIZE_HAND
#include "hand_ctrl.h"
#endif

typedef SMC_FN(params) params_t;
typedef SMC_FN(ctrl) state_t;
typedef SMC_FN(input) input_t;

static volatile smc_real sensor;

int main(void)
{
    params_t params = SMC_MACRO(PARAMS_DEFAULT);
#ifdef SIZE_HAND
    hand_ctrl ctl;
#else
    state_t ctl;
#endif
    input_t in;
    smc_real tau[SMC_N];
    int i, st;
    for (i = 0; i < SMC_N; ++i) {
        in.q[i] = sensor;
        in.qd[i] = sensor;
        in.qdd[i] = sensor;
        in.q_ref[i] = sensor;
        in.qd_ref[i] = sensor;
        in.qdd_ref[i] = sensor;
    }
#ifdef SIZE_HAND
    st = hand_setup(&ctl, &params);
    st |= hand_step(&ctl, &in, SMC_LIT(1e-3), tau);
#else
    st = SMC_FN(setup)(&ctl, &params);
    st |= SMC_FN(step)(&ctl, &in, SMC_LIT(1e-3), tau);
#endif
#ifdef SIZE_WITH_ESTIMATOR
    {
        SMC_FN(estimator) est;
        SMC_FN(estimator_params) ep = SMC_MACRO(ESTIMATOR_PARAMS_DEFAULT);
        smc_real qm[SMC_N];
        for (i = 0; i < SMC_N; ++i) {
            qm[i] = sensor;
        }
        st |= SMC_FN(estimator_setup)(&est, &ep);
        st |= SMC_FN(estimate)(&est, qm, tau, SMC_LIT(1e-3), &in);
        st |= SMC_FN(step)(&ctl, &in, SMC_LIT(1e-3), tau);
    }
#endif
#ifdef SIZE_WITH_SIM
    {
        SMC_FN(chain) plant = SMC_MACRO(PLANT_DEFAULT);
        SMC_FN(sim_input) si;
        SMC_FN(sim_state) x;
        SMC_FN(sim_output) out;
        int k;
        for (i = 0; i < SMC_N; ++i) {
            for (k = 0; k < 3; ++k) {
                si.ref[k].q[i] = si.ref[k].qd[i] = si.ref[k].qdd[i] = si.d[k][i] = sensor;
            }
            x.q[i] = x.qd[i] = x.z[i] = sensor;
        }
        st |= SMC_FN(sim_step)(&params, &plant, &si, SMC_LIT(1e-3), &x, &out);
        sensor = out.tau[0];
    }
#endif
    sensor = tau[0];
    return st;
}
