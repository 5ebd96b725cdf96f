/* smc_n.h -- pick the generated library smcN_* by the number of links SMC_N.
 *
 * For the hand-written programs that serve every N (smc_sim.c here; tools/fuzz/c/ and
 * tools/cortexm/c/ include it too): compile with -DSMC_N=<n>, -Igenerated/n<n> and, from
 * outside this folder, -Iruntime_c; this header includes smc<n>.h and names its symbols:
 *   SMC_FN(step)          -> smc<n>_step          (functions and types)
 *   SMC_MACRO(NQ)         -> SMC<n>_NQ            (macros of the header)
 *   SMC_NAME(step)        -> "smc<n>_step"        (for messages)
 */
#ifndef SMC_N_H
#define SMC_N_H

#ifndef SMC_N
#error "define SMC_N (the number of links of the generated library) when compiling this program"
#endif

#define SMC_CAT_(a, b) a##b
#define SMC_CAT(a, b) SMC_CAT_(a, b)
#define SMC_STR_(x) #x
#define SMC_STR(x) SMC_STR_(x)
#define SMC_FN(name) SMC_CAT(SMC_CAT(smc, SMC_N), SMC_CAT(_, name))
#define SMC_MACRO(name) SMC_CAT(SMC_CAT(SMC, SMC_N), SMC_CAT(_, name))
#define SMC_NAME(name) "smc" SMC_STR(SMC_N) "_" #name

#include SMC_STR(SMC_CAT(smc, SMC_N).h)

#endif /* SMC_N_H */
