/* random_calls.c -- seeded random calls to every entry point of an smcN library, with the
 * contract checks of fuzz_smc.c; for sanitizer (ASan + UBSan) and valgrind runs without
 * libFuzzer, so gcc builds it too.
 *
 * Build (N = number of links):
 *   gcc -g -O1 -fsanitize=address,undefined -fno-sanitize-recover=all -std=c99 -DSMC_N=2 \
 *       -Igenerated/n2 -Iruntime_c tools/fuzz/c/random_calls.c generated/n2/smc2.c \
 *       generated/n2/smc2_kernels.c generated/n2/smc_runtime.c -lm -o random_calls2
 * Run:  ./random_calls2 SEED COUNT
 *
 * COUNT inputs in the format of fuzz_smc.c, a quarter each of: random bytes (RAW and PERTURB
 * modes alike); PERTURB records with random moderate values; valid-ish random parameters
 * (physical chains, positive gains, random law, reading and protections) followed by a
 * random sequence of steps or simulation steps with moderate measurements; PERTURB records
 * with random special values (NaN, inf, denormal, ...).  Prints one line per entry point:
 *   <name> calls <k> ok <k> errors <k>
 * and exits 0; a contract violation aborts (exit status from abort()).
 */
#include "fuzz_smc.c"

static uint64_t g_rng;

static uint64_t rnd(void)  /* xorshift64* */
{
    g_rng ^= g_rng >> 12;
    g_rng ^= g_rng << 25;
    g_rng ^= g_rng >> 27;
    return g_rng * 2685821657736338717ULL;
}

static unsigned rnd_below(unsigned n) { return (unsigned)(rnd() % n); }

typedef struct {
    uint8_t b[4096];
    size_t n;
} buf_t;

static void put(buf_t *u, int v)
{
    if (u->n < sizeof(u->b)) u->b[u->n++] = (uint8_t)v;
}

/* field ids of build_fields() in fuzz_smc.c */
enum {
    F_LAW = 0, F_SWITCHING = 1, F_FREEZE = 2, F_DT = 3, F_L = 4, F_M = 5, F_LC = 6, F_I = 7, F_G = 8,
    F_KP = 9, F_KV = 10, F_W = 11, F_C = 12, F_PHI = 13, F_TAU_MAX = 14, F_Z_MAX = 15,
    F_Q = 21, F_QD = 22, F_QDD = 23, F_Q_REF = 24, F_QD_REF = 25, F_QDD_REF = 26,
    F_PLANT_L = 27, F_PLANT_M = 28, F_PLANT_LC = 29, F_PLANT_I = 30, F_PLANT_G = 31,
    F_X_Q = 32, F_X_QD = 33, F_VQ = 35, F_VQD = 36, F_VX = 37, F_REF0 = 38,
    F_GX = 50, F_LCY = 51, F_OFFSET = 52, F_SENSE = 53, F_PLANT_GX = 54, F_PLANT_LCY = 55, F_PLANT_OFFSET = 56,
    F_PLANT_SENSE = 57, F_FV = 58, F_FC = 59, F_ARMATURE = 60, F_PLANT_FV = 61, F_PLANT_FC = 62,
    F_PLANT_ARMATURE = 63, F_COUNT = 64
};

/* record: field el = round(64 x) (kind 3, int16 / 64) */
static void put_val(buf_t *u, int field, int el, double x)
{
    long v = lround(x * 64.0);
    if (v > 32767) v = 32767;
    if (v < -32768) v = -32768;
    put(u, field);
    put(u, el);
    put(u, 3);
    put(u, (int)(((unsigned long)v >> 8) & 0xff));
    put(u, (int)((unsigned long)v & 0xff));
}

static void put_int(buf_t *u, int field, int v)
{
    put(u, field);
    put(u, 0);
    put(u, 1);
    put(u, v & 0xff);
}

static double uni(double a, double b) { return a + (b - a) * (double)(rnd() >> 11) / 9007199254740992.0; }

/* f: the chain's field ids l, m, lc, I, g, gx, lcy, offset, sense, fv, fc, armature (the general
 * link half the time, the joint terms half the time) */
static void valid_chain(buf_t *u, const int f[12])
{
    int i, general = (int)rnd_below(2), joint = (int)rnd_below(2);
    for (i = 0; i < NQ; ++i) {
        double l = uni(0.3, 1.5), m = uni(0.2, 3.0);
        put_val(u, f[0], i, l);
        put_val(u, f[1], i, m);
        put_val(u, f[2], i, uni(0.05, 0.95) * l);
        put_val(u, f[3], i, uni(0.02, 0.3) * m * l * l);
        if (general) {
            put_val(u, f[6], i, uni(-0.2, 0.2) * l);
            put_val(u, f[7], i, uni(-1.5, 1.5));
            put_val(u, f[8], i, rnd_below(2) ? 1.0 : -1.0);
        }
        if (joint) {
            put_val(u, f[9], i, uni(0.0, 0.5));
            put_val(u, f[10], i, uni(0.0, 0.5));
            put_val(u, f[11], i, uni(0.0, 0.2) * m * l * l);
        }
    }
    put_val(u, f[4], 0, rnd_below(2) ? 9.81 : 0.0);
    if (general) put_val(u, f[5], 0, uni(-3.0, 3.0));
}

static void moderate_inputs(buf_t *u)
{
    int i, k;
    for (i = 0; i < NQ; ++i) {
        put_val(u, F_Q, i, uni(-3.0, 3.0));
        put_val(u, F_QD, i, uni(-2.0, 2.0));
        put_val(u, F_QDD, i, uni(-5.0, 5.0));
        put_val(u, F_Q_REF, i, uni(-3.0, 3.0));
        put_val(u, F_QD_REF, i, uni(-1.0, 1.0));
        put_val(u, F_QDD_REF, i, uni(-1.0, 1.0));
        put_val(u, F_X_Q, i, uni(-1.0, 1.0));
        put_val(u, F_X_QD, i, uni(-1.0, 1.0));
        put_val(u, F_VQ, i, uni(-3.0, 3.0));
        put_val(u, F_VQD, i, uni(-2.0, 2.0));
        put_val(u, F_VX, i, uni(-10.0, 10.0));
        for (k = 0; k < 12; ++k) {
            put_val(u, F_REF0 + k, i, uni(-2.0, 2.0));
        }
    }
}

/* valid-ish parameters, then (sequence ops) random steps with moderate measurements */
static void gen_valid(buf_t *u)
{
    static const int model_f[12] = {F_L, F_M, F_LC, F_I, F_G, F_GX, F_LCY, F_OFFSET, F_SENSE, F_FV, F_FC,
                                    F_ARMATURE};
    static const int plant_f[12] = {F_PLANT_L, F_PLANT_M, F_PLANT_LC, F_PLANT_I, F_PLANT_G, F_PLANT_GX,
                                    F_PLANT_LCY, F_PLANT_OFFSET, F_PLANT_SENSE, F_PLANT_FV, F_PLANT_FC,
                                    F_PLANT_ARMATURE};
    int op = (int)rnd_below(7), i, steps;
    put(u, 0x80 | op);
    valid_chain(u, model_f);
    valid_chain(u, plant_f);
    put_int(u, F_LAW, (int)rnd_below(SMC_LAW_COUNT));
    put_int(u, F_SWITCHING, (int)rnd_below(3));
    put_int(u, F_FREEZE, (int)rnd_below(2));
    put_val(u, F_DT, 0, rnd_below(2) ? 1.0 / 64.0 : 1.0 / 512.0);
    for (i = 0; i < NQ; ++i) {
        double a = uni(0.5, 4.0);
        put_val(u, F_KP, i, a * a);
        put_val(u, F_KV, i, 2.0 * a);
        put_val(u, F_W, i, uni(0.0, 5.0));
        put_val(u, F_C, i, uni(0.5, 4.0));
        put_val(u, F_PHI, i, uni(0.02, 0.5));
        put_val(u, F_TAU_MAX, i, rnd_below(2) ? 0.0 : uni(0.5, 20.0));
        put_val(u, F_Z_MAX, i, rnd_below(2) ? 0.0 : uni(0.05, 5.0));
    }
    moderate_inputs(u);
    if (op == 5 || op == 6) {
        if (op == 5) put(u, 0xff);  /* setup */
        steps = 1 + (int)rnd_below(40);
        for (i = 0; i < steps; ++i) {
            if (rnd_below(4) == 0) moderate_inputs(u);
            if (rnd_below(16) == 0) put_val(u, F_Q + (int)rnd_below(6), (int)rnd_below(NQ), uni(-100.0, 100.0));
            if (op == 5 && rnd_below(8) == 0) {  /* gain scheduling: new gains, then update */
                put_val(u, F_KP + (int)rnd_below(3), (int)rnd_below(NQ), uni(0.0, 10.0));
                put(u, 0xfe);
            }
            put(u, 0xff);
        }
    }
}

static void gen_random_bytes(buf_t *u)
{
    size_t n = 1 + rnd_below(rnd_below(2) ? 64 : 1200), i;
    for (i = 0; i < n; ++i) put(u, (int)(rnd() & 0xff));
}

static void gen_records(buf_t *u, int specials)
{
    int k, nrec = 1 + (int)rnd_below(12);
    put(u, 0x80 | (int)rnd_below(8) | (rnd_below(16) == 0 ? 0x40 : 0));
    if (u->b[0] & 0x40) put(u, (int)rnd_below(5));
    for (k = 0; k < nrec; ++k) {
        int field = (int)rnd_below(F_COUNT), el = (int)rnd_below(NQ);
        if (rnd_below(6) == 0) {
            put(u, 0xff);
            continue;
        }
        if (specials) {
            put(u, field);
            put(u, el);
            put(u, 1);
            put(u, (int)rnd_below(16));
        } else if (field <= F_FREEZE || field == 20) {
            put_int(u, field, (int)rnd_below(8) - 2);
        } else {
            put(u, field);
            put(u, el);
            put(u, (int)rnd_below(8));  /* any kind, random payload */
            put(u, (int)(rnd() & 0xff));
            put(u, (int)(rnd() & 0xff));
            put(u, (int)(rnd() & 0xff));
        }
    }
}

int main(int argc, char **argv)
{
    static buf_t u;
    unsigned long count, it;
    int op, st;
    if (argc != 3) {
        fprintf(stderr, "usage: %s SEED COUNT\n", argv[0]);
        return 2;
    }
    g_rng = 0x9e3779b97f4a7c15ULL ^ (uint64_t)strtoull(argv[1], NULL, 10);
    if (!g_rng) g_rng = 1;
    count = strtoul(argv[2], NULL, 10);
    for (it = 0; it < count; ++it) {
        u.n = 0;
        switch (it % 4) {
        case 0: gen_random_bytes(&u); break;
        case 1: gen_records(&u, 0); break;
        case 2: gen_valid(&u); break;
        default: gen_records(&u, 1); break;
        }
        LLVMFuzzerTestOneInput(u.b, u.n);
    }
    for (op = 0; op < OP_STRINGS; ++op) {
        unsigned long calls = 0;
        for (st = 0; st < SMC_STATUS_COUNT; ++st) calls += g_calls[op][st];
        printf("%s calls %lu ok %lu errors %lu\n", g_op_names[op], calls, g_calls[op][SMC_OK],
               calls - g_calls[op][SMC_OK]);
    }
    return 0;
}
