"""The runtime's two protection loops agree bit for bit (``runtime_c/smc_runtime.h``).

``smcN_step`` calls ``smc_protect_all`` when every protection is compiled in and
``smc_protect`` otherwise; the header promises that the first gives what the second gives
with all three limits, bit for bit, NaN included.  A C driver runs both on two joints over
every combination of z, z' and the unclipped torque of joint 1 from a grid of edge values
(+-0, +-1, a limit and its neighbours one ulp away, +-1e30, +-inf, NaN), three torques of
joint 2 (within, beyond the limit, NaN: the freeze that one joint's saturation puts on both),
three sets of limits (finite; +inf; each joint one finite and one +inf), freeze on and off and two dt, and compares the
five output blocks with memcmp and the two return values; in double and in float.  A planted
difference (the z clip of ``smc_protect_all`` as a plain min-max, which differs for NaN) is
reported, so the comparison can fail.
"""

from __future__ import annotations

import pytest

from conftest import PRECISIONS, REPO, WARN, check, precision_flags, run

DRIVER = r"""
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "smc_runtime.h"

#define NV 15
#ifdef SMC_REAL_FLOAT
#define NEXT nextafterf
#else
#define NEXT nextafter
#endif
int main(void)
{
    const smc_real lim1 = SMC_LIT(1.5);
    smc_real v[NV];
    const smc_real u2s[3] = { SMC_LIT(0.25), SMC_LIT(7.0), (smc_real)NAN };
    const smc_real dts[2] = { SMC_LIT(0.001), SMC_LIT(0.25) };
    long cases = 0, bad = 0;
    int a, b, c, k, s, f, d;
    v[0] = SMC_LIT(0.0); v[1] = -SMC_LIT(0.0); v[2] = SMC_LIT(1.0); v[3] = -SMC_LIT(1.0);
    v[4] = lim1; v[5] = -lim1; v[6] = NEXT(lim1, SMC_LIT(10.0));
    v[7] = -NEXT(lim1, SMC_LIT(10.0)); v[8] = NEXT(lim1, SMC_LIT(0.0));
    v[9] = SMC_LIT(1e30); v[10] = -SMC_LIT(1e30); v[11] = (smc_real)INFINITY;
    v[12] = -(smc_real)INFINITY; v[13] = (smc_real)NAN; v[14] = SMC_LIT(0.375);
    for (a = 0; a < NV; ++a) for (b = 0; b < NV; ++b) for (c = 0; c < NV; ++c)
    for (k = 0; k < 3; ++k) for (s = 0; s < 3; ++s) for (f = 0; f < 2; ++f) for (d = 0; d < 2; ++d) {
        /* lim: tau_max (2), z_max (2), freeze; the limit sets: finite, +inf, mixed */
        smc_real lim[5];
        const smc_real z[2] = { v[a], SMC_LIT(0.5) };
        smc_real o1[10], o2[10];
        int r1, r2;
        lim[0] = (s == 1) ? (smc_real)INFINITY : lim1;
        lim[1] = (s == 0) ? SMC_LIT(2.0) : (smc_real)INFINITY;
        lim[2] = (s == 0) ? lim1 : (smc_real)INFINITY;
        lim[3] = (s == 1) ? (smc_real)INFINITY : SMC_LIT(2.0);
        lim[4] = f ? SMC_LIT(1.0) : SMC_LIT(0.0);
        /* blocks: z[k+1] (written), s, tau_sw, tau before the limit, z' */
        o1[0] = SMC_LIT(-9.0); o1[1] = SMC_LIT(-9.0);
        o1[2] = v[(a + b) % NV]; o1[3] = SMC_LIT(0.125);
        o1[4] = SMC_LIT(0.0625); o1[5] = v[(b + c) % NV];
        o1[6] = v[c]; o1[7] = u2s[k];
        o1[8] = v[b]; o1[9] = SMC_LIT(-0.75);
        memcpy(o2, o1, sizeof o1);
        r1 = smc_protect(2, dts[d], z, lim, &lim[2], lim[4] > SMC_LIT(0.0), o1);
        r2 = smc_protect_all(2, dts[d], z, lim, o2);
        ++cases;
        if (r1 != r2 || memcmp(o1, o2, sizeof o1) != 0) {
            if (bad < 5) printf("differ: z %g z' %g u %g u2 %g limits %d freeze %d\n", (double)v[a],
                                (double)v[b], (double)v[c], (double)u2s[k], s, f);
            ++bad;
        }
    }
    printf("cases %ld differ %ld\n", cases, bad);
    return bad != 0;
}
"""


def _run(tmp_path, precision: str, runtime_c: str):
    (tmp_path / "smc_runtime.c").write_text(runtime_c)
    (tmp_path / "smc_runtime.h").write_text((REPO / "runtime_c" / "smc_runtime.h").read_text())
    (tmp_path / "drive.c").write_text(DRIVER)
    exe = tmp_path / f"drive-{precision}"
    flags = ["-std=c99", "-O2", *[w for w in WARN if w not in ("-Wdouble-promotion", "-Wfloat-conversion")]]
    check(
        run(["gcc", *flags, *precision_flags(precision), f"-I{tmp_path}", tmp_path / "drive.c",
             tmp_path / "smc_runtime.c", "-lm", "-o", exe]),
        f"build the protect driver ({precision})",
    )  # fmt: skip
    return run([exe])


@pytest.mark.parametrize("precision", PRECISIONS)
def test_protect_all_is_protect_bit_for_bit(tmp_path, precision):
    proc = _run(tmp_path, precision, (REPO / "runtime_c" / "smc_runtime.c").read_text())
    assert proc.returncode == 0, proc.stdout
    assert proc.stdout.strip() == f"cases {15**3 * 3 * 3 * 2 * 2} differ 0"


def test_a_planted_difference_is_reported(tmp_path):
    src = (REPO / "runtime_c" / "smc_runtime.c").read_text()
    old = "        } else if (!(x > -zm)) { /* a NaN too, as the max-then-min selects */"
    assert src.count(old) == 1
    proc = _run(tmp_path, "double", src.replace(old, "        } else if (x < -zm) {"))
    assert proc.returncode == 1 and "z' nan" in proc.stdout, proc.stdout  # z + dt z' is NaN
