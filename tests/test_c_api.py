"""The generated C API, compiled into a shared library and called through ctypes.

Every function of ``smcN.h`` is compared with the sympy model
(``derive_dynamics(n).numeric(chain)``: H, M, G) and with numpy re-statements of the
equations in ``templates/smc.h.j2``'s comment and ``derive/codegen/controller.py``'s docstring,
written here and sharing nothing with the CasADi path:

* ``smcN_inverse_dynamics``  tau = H qdd + M qd + G;
* ``smcN_forward_dynamics``  qdd = solve(H, tau - M qd - G);
* ``smcN_step`` for each switching reading: tau, the next z, S and tau_sw, and the tau_max
  saturation;
* ``smcN_sim_step``: one RK4 step of x = [q, qd, z] with the stage references given
  explicitly, sgn(S) per stage, an 'actual' plant different from the nominal model and a
  disturbance;
* the controller object: ``smcN_setup`` (validates once, resets), ``smcN_update`` (gain
  scheduling keeps z, refuses another law or reading), ``smcN_reset``; ``smc_status_str``,
  ``smc_switching_str``; the status codes of ``runtime_c/smc_runtime.h`` for non-finite and
  out-of-range input, with outputs and state left byte-for-byte untouched; NULL pointers; a
  singular inertia matrix;
* the ctypes mirror of the structs against sizeof/offsetof computed by the C compiler.

Tolerances
----------
double: the norm-wise relative error max|c - ref| / max|ref| <= 1e-12.

float: the C inputs are float numbers and the reference is evaluated in double at exactly
those numbers, so only the library's own rounding is measured.  A recursive sum or dot
product of k terms computed in precision u has an error <= k u sum|terms| (Higham's
gamma_k); the O(n) programs, the LDL^T solve and the RK4 stages chain O(n) such operations
per output, and sin/cos of an absolute angle phi_a = q_1 + ... + q_a carry a further O(a u
|phi_a|).  The bound used is therefore

    max|c - ref| <= 16 n eps_f max(scale),    eps_f = 2^-23,

with ``scale`` the size of the terms, per output: |H||qdd| + |M||qd| + |G| (inverse
dynamics), |H^-1| (|tau| + |M||qd| + |G| + |H||qdd|) (forward dynamics; the condition number
enters through |H^-1| |H|), |H0| (|v| + |z|) + |M0||qd| + |G0| with |v| = |qdd_ref| + |Kv|
(|qd| + |qd_ref|) + |Kp| (|q| + |q_ref|) (torque), |v| + |qdd| (S), |z| + dt |H0| |W| (next
z), and |x| + dt (sum of the stages' sizes) for the RK4 step.  Measured (this machine, gcc
-O2, 200 random chains and states per n for the dynamics, 30 per n and reading for the step
and the RK4 step): the largest ratio max|c - ref| / (eps_f max(scale)) is 4.5 (inverse
dynamics, n = 6; 2.7 for n = 2), 2.0 (forward dynamics), 3.0 (step: tau_sw; tau 1.5, S 0.7,
z 1.9) and 2.9 (RK4 step: tau; x 0.5).  The bound 16 n (32 for n = 2 ... 96 for n = 6) has a
margin of 10-20; a wrong term, stage or reading is off by orders of magnitude more.  In
double the measured worst relative error is 1.4e-13 (forward dynamics, n = 6), 3e-14
elsewhere.
"""

from __future__ import annotations

import ctypes
import functools
import math
import re
import shutil
from dataclasses import dataclass, replace

import numpy as np
import pytest

from conftest import (
    EPS,
    PRECISIONS,
    SMC_E_DT,
    SMC_E_INPUT,
    SMC_E_LAW,
    SMC_E_NONFINITE,
    SMC_E_NOT_PD,
    SMC_E_NULL,
    SMC_E_PARAM,
    SMC_E_STATE,
    SMC_E_SWITCHING,
    SMC_OK,
    SWITCHING,
    make_random_chain,
    raw,
    rounded,
    to_np,
)
from derive import PlanarChain, derive_dynamics, load_library
from derive.codegen.clib import LAWS
from derive.codegen.status import STATUSES
from derive.model.laws import CONTROL_LAWS, READING_VALUES, SWITCHING_READINGS

NS = (2, 3, 6)
SEEDS = (0, 1, 2)
READINGS = tuple(SWITCHING)
REL_DOUBLE = 1e-12


_STRUCT_RE = re.compile(r"typedef struct \{\n(.*?)\n\} (\w+);", re.S)
_FIELD_RE = re.compile(r"^\s*(smc_real|int|\w+)\s+(\w+)((?:\s*\[[^\]]+\])*)\s*;")
_DEFINE_RE = re.compile(r"^#define (\w+) (\d+)\s*(?:/\*.*)?$", re.M)


def parse_header(text: str, prefix: str) -> dict[str, list[tuple[str, str, tuple[int, ...]]]]:
    """``{struct: [(field, base type, dims)]}`` of every ``typedef struct`` of a generated header,
    read from its text: a reading independent of the generator's table of structs
    (derive/codegen/structs.py), which both the header and the self-description are made from.
    Array sizes may use the header's integer macros and ``+ - * ( )``; struct names and
    struct-typed fields' types are given without ``prefix``."""
    macros = {m.group(1): int(m.group(2)) for m in _DEFINE_RE.finditer(text)}
    macros.setdefault(f"{prefix.upper()}NX", 3 * macros[f"{prefix.upper()}NQ"])
    out: dict[str, list[tuple[str, str, tuple[int, ...]]]] = {}
    for body, name in _STRUCT_RE.findall(text):
        fields: list[tuple[str, str, tuple[int, ...]]] = []
        for line in body.splitlines():
            line = re.sub(r"/\*.*?\*/", "", line).strip()
            if not line:
                continue
            m = _FIELD_RE.match(line)
            assert m, f"{name}: cannot read the field declaration {line!r}"
            dims = []
            for d in re.findall(r"\[([^\]]+)\]", m.group(3)):
                expr = re.sub(r"\b[A-Z_][A-Z0-9_]*\b", lambda mm: str(macros[mm.group(0)]), d)
                assert re.fullmatch(r"[\d\s()+*-]+", expr), f"{name}.{m.group(2)}: array size {d!r}"
                dims.append(int(eval(expr)))  # noqa: S307 - digits and + - * ( ) only
            base = m.group(1)
            if base not in ("smc_real", "int"):
                base = base.removeprefix(prefix)
            fields.append((m.group(2), "real" if base == "smc_real" else base, tuple(dims)))
        out[name.removeprefix(prefix)] = fields
    return out


def _float_bound(n: int) -> float:
    """Multiple of eps_f * max(scale) allowed in float (module docstring)."""
    return 16.0 * n


@pytest.fixture(scope="module")
def libs(smc):
    """All libraries this module uses, compiled two at a time."""
    smc.prebuild([(n, p) for n in (1,) + NS for p in PRECISIONS])
    return smc


def assert_close(actual, expected, scale, precision: str, n: int, what: str) -> float:
    """double: norm-wise relative error <= 1e-12; float: <= 16 n eps_f max(scale).

    Returns the error in units of the bound's unit (for information).
    """
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, what
    assert np.all(np.isfinite(actual)), f"{what}: non-finite result {actual}"
    err = float(np.max(np.abs(actual - expected)))
    if precision == "double":
        unit = max(float(np.max(np.abs(expected))), 1e-300)
        bound = REL_DOUBLE * unit
    else:
        unit = EPS["float"] * float(np.max(scale))
        bound = _float_bound(n) * unit
    assert err <= bound, (
        f"{what} ({precision}, n={n}): max abs error {err:.3e} > bound {bound:.3e}\n  C:   {actual}\n  ref: {expected}"
    )
    return err / unit


# ---------------------------------------------------------------------------------------
# numpy statements of the equations (smc.h.j2 comment, derive/codegen/controller.py docstring)
# ---------------------------------------------------------------------------------------
def saturate(tau, tau_max):
    """tau_max = 0 means no limit (smcN_params.tau_max)."""
    if tau_max is None:
        return tau
    lim = np.where(np.asarray(tau_max) > 0, tau_max, np.inf)
    return np.clip(tau, -lim, lim)


def switching_rate(reading, H0, S, w):
    """z' = sgn(S) W | sgn(S) (H0 W) | H0 (sgn(S) W); sgn(0) = 0."""
    sg = np.sign(S)
    if reading == "lyapunov":
        return sg * w
    if reading == "paper-literal":
        return sg * (H0 @ w)
    if reading == "step3":
        return H0 @ (sg * w)
    raise ValueError(reading)


def control(num0, reading, q, qd, qr, qrd, qrdd, z, kp, kv, tau_max):
    """tau = tau_eq + tau_sw (saturated), with tau_eq = H0 (qdd_ref - Kv e' - Kp e) + M0 qd + G0.

    Returns (tau, tau_sw, e, ed, scales) with scales the sizes of the terms (float bound).
    """
    H0, M0, G0 = num0.H(q), num0.M(q, qd), num0.G(q)
    e, ed = q - qr, qd - qrd
    v = qrdd - kv * ed - kp * e
    tau_sw = -H0 @ z if reading == "lyapunov" else -z
    tau = saturate(H0 @ v + M0 @ qd + G0 + tau_sw, tau_max)
    vs = np.abs(qrdd) + np.abs(kv) * (np.abs(qd) + np.abs(qrd)) + np.abs(kp) * (np.abs(q) + np.abs(qr))
    aH = np.abs(H0)
    scales = {
        "H0": H0,
        "v": vs,
        "tau": aH @ (vs + np.abs(z)) + np.abs(M0) @ np.abs(qd) + np.abs(G0),
        "tau_sw": aH @ np.abs(z) if reading == "lyapunov" else np.abs(z),
    }
    return tau, tau_sw, e, ed, scales


def sliding(qdd, qrdd, e, ed, kp, kv):
    """S = (qdd - qdd_ref) + Kv e' + Kp e."""
    return (qdd - qrdd) + kv * ed + kp * e


def fd_scale(num, q, qd, tau, qdd, tau_scale=0.0):
    H = num.H(q)
    return np.abs(np.linalg.inv(H)) @ (
        np.abs(tau) + tau_scale + np.abs(num.M(q, qd)) @ np.abs(qd) + np.abs(num.G(q)) + np.abs(H) @ np.abs(qdd)
    )


# ---------------------------------------------------------------------------------------
# random cases
# ---------------------------------------------------------------------------------------
@dataclass
class Case:
    chain: PlanarChain
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    qr: np.ndarray
    qrd: np.ndarray
    qrdd: np.ndarray
    z: np.ndarray
    kp: np.ndarray
    kv: np.ndarray
    w: np.ndarray
    dt: float


def make_case(n: int, seed: int, precision: str, salt: int = 0) -> Case:
    """Random chain (with gravity), state, reference, gains; every number representable in the
    library's precision; |S| >= 0.05 on every joint so that sgn(S) is not decided by round-off,
    and S of both signs (n > 1): with all signs equal, sgn(S) (H0 W) = H0 (sgn(S) W) and the
    paper-literal and step3 readings could not be told apart."""
    rng = np.random.default_rng([n, seed, salt])
    while True:

        def u(lo, hi, rng=rng):
            return rounded(rng.uniform(lo, hi, n), precision)

        c = Case(
            chain=make_random_chain(rng, n, g=float(rng.uniform(5.0, 15.0)), precision=precision),
            q=u(-np.pi, np.pi),
            qd=u(-2, 2),
            qdd=u(-3, 3),
            qr=u(-np.pi, np.pi),
            qrd=u(-2, 2),
            qrdd=u(-3, 3),
            z=u(-1, 1),
            kp=u(1, 10),
            kv=u(1, 6),
            w=u(0.5, 3),
            dt=float(rounded(rng.uniform(1e-3, 2e-2), precision)),
        )
        S = sliding(c.qdd, c.qrdd, c.q - c.qr, c.qd - c.qrd, c.kp, c.kv)
        if np.min(np.abs(S)) >= 0.05 and (n == 1 or (np.any(S > 0) and np.any(S < 0))):
            return c


def make_params(t, chain: PlanarChain, c: Case, reading: str, tau_max=None):
    p = t.params()
    p.model = t.make_chain(chain)
    p.kp[:], p.kv[:], p.w[:] = c.kp.tolist(), c.kv.tolist(), c.w.tolist()
    p.tau_max[:] = [0.0] * t.n if tau_max is None else list(tau_max)
    p.switching = SWITCHING[reading]
    return p


def make_input(t, c: Case):
    i = t.input()
    i.q[:], i.qd[:], i.qdd[:] = c.q.tolist(), c.qd.tolist(), c.qdd.tolist()
    i.q_ref[:], i.qd_ref[:], i.qdd_ref[:] = c.qr.tolist(), c.qrd.tolist(), c.qrdd.tolist()
    return i


def ref_step(c: Case, reading: str, tau_max=None):
    """Expected (tau, z_next, S, tau_sw) of one sampled step and the float scales."""
    num0 = derive_dynamics(len(c.q)).numeric(c.chain)
    tau, tau_sw, e, ed, sc = control(num0, reading, c.q, c.qd, c.qr, c.qrd, c.qrdd, c.z, c.kp, c.kv, tau_max)
    S = sliding(c.qdd, c.qrdd, e, ed, c.kp, c.kv)
    z_next = c.z + c.dt * switching_rate(reading, sc["H0"], S, c.w)
    zs = np.abs(c.w) if reading == "lyapunov" else np.abs(sc["H0"]) @ np.abs(c.w)
    scales = {"tau": sc["tau"], "z": np.abs(c.z) + c.dt * zs, "s": sc["v"] + np.abs(c.qdd), "tau_sw": sc["tau_sw"]}
    return (tau, z_next, S, tau_sw), scales


def call_step(lib, c: Case, reading: str, tau_max=None):
    t = lib.t
    params = make_params(t, c.chain, c, reading, tau_max)
    ctrl = t.ctrl()
    assert lib.setup(ctrl, params) == SMC_OK
    ctrl.z[:] = c.z.tolist()
    tau = t.array()
    st = lib.step(ctrl, make_input(t, c), c.dt, tau)
    return st, tau, ctrl


# ---------------------------------------------------------------------------------------
# layout and small functions
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("n", (1,) + NS)
def test_struct_layout_matches_header(libs, n, precision):
    """The library's self-description (smcN_describe) names every struct and field of the header
    with the header's types and dimensions, and the ctypes mirror built from it has the C
    compiler's sizeof/offsetof for each; the enum values and the laws built in are the tables'."""
    lib = libs.lib(n, precision)
    assert lib.sizeof_real() == (8 if precision == "double" else 4)
    assert lib.c_layout() == lib.t.layout()
    header = (lib.lib.folder / f"smc{n}.h").read_text()
    assert lib.t.decl == parse_header(header, f"smc{n}_")
    assert lib.n == n == lib.t.macros["NQ"]
    for name in ("NPK", "NDK", "NCHAIN", "THETA_PER_JOINT"):
        m = re.search(rf"^#define SMC{n}_{name} (\d+)", header, re.M)
        assert m and int(m.group(1)) == lib.t.macros[name], name
    assert lib.t.laws == LAWS and lib.t.readings == READING_VALUES
    assert lib.t.built_laws == list(CONTROL_LAWS) and lib.t.built_readings == list(SWITCHING_READINGS)
    for code, name in enumerate(CONTROL_LAWS):
        assert lib.lib.c.smc_law_str(code).decode()  # every value of the table has a text
        assert lib.t.laws[name] == code


@pytest.mark.parametrize(
    "edit",
    [
        ('"field chain m real 1"', '"field chain m real 2"'),  # a wrong dimension
        ('"field params kv real 1"', '"field params kv int 1"'),  # a wrong type
        ('"law smc-sat",', '"law smc-tanh",'),  # a law named wrongly
    ],
)
def test_wrong_self_description_is_refused(libs, tmp_path, edit):
    """A self-description that does not match what the compiler laid out (or the laws table) is
    refused at load: the numbers come from the compiler, the words must agree.  A wrong word
    that lays out the same (int for a double after which the next double is aligned anyway) is
    found by the comparison with the header (test_struct_layout_matches_header's check)."""
    src = libs.gen(1)  # (the smallest library: the cheapest compile)
    dst = tmp_path / "n1"
    shutil.copytree(src, dst)
    text = (dst / "smc1_describe.c").read_text()
    assert text.count(edit[0]) == 1
    (dst / "smc1_describe.c").write_text(text.replace(*edit))
    try:
        lib = load_library(dst)
    except RuntimeError as exc:
        assert re.search("does not match the compiled layout|smc_law", str(exc)), exc
    else:
        assert lib.types.decl != parse_header((dst / "smc1.h").read_text(), "smc1_")


def test_status_str(libs):
    """Distinct non-empty texts for every code 0 ... SMC_STATUS_COUNT - 1 (at least the nine of
    the issue, 0 ... 8), 'unknown status' for anything else."""
    lib = libs.lib(2, "double")
    count = lib.status_count
    assert count >= 9
    texts = [lib.status_str(k) for k in range(count)]
    assert all(isinstance(s, bytes) and s.strip() for s in texts), texts
    assert len(set(texts)) == count, texts
    assert b"unknown status" not in texts
    for k in (-1, count, count + 1, 1000, -(2**31), 2**31 - 1):
        assert lib.status_str(k) == b"unknown status", k
    assert [lib.switching_str(k) for k in range(3)] == [b"lyapunov", b"paper-literal", b"step3"]
    assert lib.switching_str(3) == b"unknown" and lib.switching_str(-1) == b"unknown"
    # the compiled runtime's codes and texts are the status table's (derive/codegen/status.py)
    assert count == len(STATUSES)
    assert [t.decode() for t in texts] == [s.message for s in STATUSES]


@pytest.mark.parametrize("precision", PRECISIONS)
def test_setup_resets_state(libs, precision):
    """setup overwrites whatever the struct held: z, s, tau_sw, tau zero, status SMC_OK, a
    kernel selected; a second setup of a used controller resets it again."""
    lib = libs.lib(3, precision)
    t = lib.t
    c = make_case(3, 0, precision)
    params = make_params(t, c.chain, c, "lyapunov")
    ctrl = t.ctrl()
    for _ in range(2):
        ctypes.memset(ctypes.addressof(ctrl), 0x5A, ctypes.sizeof(ctrl))
        assert lib.setup(ctrl, params) == SMC_OK
        for f in ("z", "s", "tau_sw", "tau"):
            assert to_np(getattr(ctrl, f)).tolist() == [0.0] * 3, f
        assert ctrl.status == SMC_OK and ctrl.kernel >= 1
        assert lib.step(ctrl, make_input(t, c), c.dt, t.array()) == SMC_OK


# ---------------------------------------------------------------------------------------
# dynamics against the sympy model
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", NS)
def test_inverse_dynamics(libs, n, seed, precision):
    lib = libs.lib(n, precision)
    t = lib.t
    c = make_case(n, seed, precision)
    num = derive_dynamics(n).numeric(c.chain)
    H, M, G = num.H(c.q), num.M(c.q, c.qd), num.G(c.q)
    expected = H @ c.qdd + M @ c.qd + G
    out = t.array()
    assert lib.inverse_dynamics(t.make_chain(c.chain), t.vec(c.q), t.vec(c.qd), t.vec(c.qdd), out) == SMC_OK
    scale = np.abs(H) @ np.abs(c.qdd) + np.abs(M) @ np.abs(c.qd) + np.abs(G)
    assert_close(to_np(out), expected, scale, precision, n, "inverse_dynamics")
    # gravity really enters (the test would not see a dropped G otherwise)
    assert np.max(np.abs(G)) > 0.1 * np.max(np.abs(expected))


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", NS)
def test_forward_dynamics(libs, n, seed, precision):
    lib = libs.lib(n, precision)
    t = lib.t
    c = make_case(n, seed, precision)
    num = derive_dynamics(n).numeric(c.chain)
    tau = rounded(np.random.default_rng([n, seed, 7]).uniform(-5, 5, n), precision)
    H, M, G = num.H(c.q), num.M(c.q, c.qd), num.G(c.q)
    expected = np.linalg.solve(H, tau - M @ c.qd - G)
    out = t.array()
    assert lib.forward_dynamics(t.make_chain(c.chain), t.vec(c.q), t.vec(c.qd), t.vec(tau), out) == SMC_OK
    assert_close(to_np(out), expected, fd_scale(num, c.q, c.qd, tau, expected), precision, n, "forward_dynamics")
    # and back: the two library functions invert each other
    back = t.array()
    assert lib.inverse_dynamics(t.make_chain(c.chain), t.vec(c.q), t.vec(c.qd), out, back) == SMC_OK
    if precision == "double":
        assert_close(to_np(back), tau, None, precision, n, "inverse(forward(tau))")


# ---------------------------------------------------------------------------------------
# the controller step
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("reading", READINGS)
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", NS)
def test_step(libs, n, seed, reading, precision):
    """tau, next z, S and tau_sw of smcN_step for one switching reading."""
    lib = libs.lib(n, precision)
    c = make_case(n, seed, precision)
    (tau, z_next, S, tau_sw), sc = ref_step(c, reading)
    st, tau_out, state = call_step(lib, c, reading)
    assert st == SMC_OK and state.status == SMC_OK
    assert_close(to_np(tau_out), tau, sc["tau"], precision, n, "tau")
    assert to_np(state.tau).tolist() == to_np(tau_out).tolist()
    assert_close(to_np(state.z), z_next, sc["z"], precision, n, "z_next")
    assert_close(to_np(state.s), S, sc["s"], precision, n, "S")
    assert_close(to_np(state.tau_sw), tau_sw, sc["tau_sw"], precision, n, "tau_sw")


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("n", NS)
def test_step_readings_differ(libs, n, precision):
    """The three readings are really different laws (the dispatch is not a no-op)."""
    lib = libs.lib(n, precision)
    c = make_case(n, 0, precision)
    zs = [to_np(call_step(lib, c, r)[2].z) for r in READINGS]
    taus = [to_np(call_step(lib, c, r)[1]) for r in READINGS]
    assert np.max(np.abs(zs[0] - zs[1])) > 1e-4 and np.max(np.abs(zs[1] - zs[2])) > 1e-4
    assert np.max(np.abs(taus[0] - taus[1])) > 1e-3


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("reading", READINGS)
@pytest.mark.parametrize("n", NS)
def test_step_tau_max_saturation(libs, n, reading, precision):
    """tau_max clamps each joint to [-tau_max, tau_max]; 0 means no limit; z, S, tau_sw unaffected."""
    lib = libs.lib(n, precision)
    c = make_case(n, 1, precision, salt=3)
    (tau_free, z_next, S, tau_sw), sc = ref_step(c, reading)
    # joint 0: active limit; joint 1 (if any): no limit (0); joint 2 (if any): inactive limit; rest active
    tmax = rounded(0.5 * np.abs(tau_free), precision)
    tmax[0] = rounded(0.25 * abs(tau_free[0]), precision)
    if n > 1:
        tmax[1] = 0.0
    if n > 2:
        tmax[2] = rounded(2.0 * abs(tau_free[2]) + 1.0, precision)
    expected = saturate(tau_free, tmax)
    st, tau_out, state = call_step(lib, c, reading, tau_max=tmax)
    assert st == SMC_OK
    got = to_np(tau_out)
    active = [0] + list(range(3, n))
    for i in active:  # clamped exactly to the limit, with the sign of the free torque
        assert got[i] == math.copysign(tmax[i], tau_free[i]), (i, got[i], tmax[i], tau_free[i])
    assert_close(got, expected, sc["tau"], precision, n, "saturated tau")
    assert to_np(state.tau).tolist() == got.tolist()
    # the torque before the limit is kept beside it (what the limit cut off)
    assert_close(to_np(state.tau_unsat), tau_free, sc["tau"], precision, n, "tau_unsat (saturated)")
    assert to_np(state.tau_unsat)[0] != got[0]
    assert_close(to_np(state.z), z_next, sc["z"], precision, n, "z_next (saturated)")
    assert_close(to_np(state.s), S, sc["s"], precision, n, "S (saturated)")
    assert_close(to_np(state.tau_sw), tau_sw, sc["tau_sw"], precision, n, "tau_sw (saturated)")


@pytest.mark.parametrize("precision", PRECISIONS)
def test_step_may_write_its_torque_into_the_controller(libs, precision):
    """tau_out may be ctrl.tau itself (a firmware reading the torque where the controller keeps
    it): the same torque and state as with a separate array."""
    lib = libs.lib(2, precision)
    c = make_case(2, 4, precision)
    st, tau, ref = call_step(lib, c, "lyapunov")
    assert st == SMC_OK
    t = lib.t
    ctrl = t.ctrl()
    assert lib.setup(ctrl, make_params(t, c.chain, c, "lyapunov")) == SMC_OK
    ctrl.z[:] = c.z.tolist()
    assert lib.step(ctrl, make_input(t, c), c.dt, ctrl.tau) == SMC_OK
    assert to_np(ctrl.tau).tolist() == to_np(tau).tolist() and to_np(ctrl.z).tolist() == to_np(ref.z).tolist()


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("n", NS)
def test_step_z_max_holds_at_and_clips_beyond_the_bound(libs, n, precision):
    """Anti-windup of the sampled step (lyapunov reading, z' = sgn(S) W): a joint at its bound
    pushing outwards stays exactly at it, one beyond it (z_max lowered by an update) is clipped
    to it, one at the bound pushing inwards moves by dt W, a joint without a bound (0) moves
    freely; the step computes this with the clip alone (smc_protect; controller.anti_windup says why)."""
    lib = libs.lib(n, precision)
    c = make_case(n, 2, precision, salt=5)
    S = sliding(c.qdd, c.qrdd, c.q - c.qr, c.qd - c.qrd, c.kp, c.kv)
    zmax = rounded(np.full(n, 0.375), precision)
    z0 = np.sign(S) * zmax  # every joint at its bound, pushing outwards
    z0[0] = np.sign(S[0]) * 2.0 * zmax[0]  # joint 0 beyond its bound
    want = np.sign(S) * zmax
    real = np.float32 if precision == "float" else np.float64  # z + dt (sgn(S) W) as the C computes it

    def moved(i):
        return float(real(z0[i]) + real(c.dt) * (real(np.sign(S[i])) * real(c.w[i])))

    if n > 1:
        z0[1] = -np.sign(S[1]) * zmax[1]  # joint 1 at its bound, pushing inwards
        want[1] = moved(1)
    if n > 2:
        zmax[2] = 0.0  # joint 2 unbounded: z + dt W sgn(S)
        want[2] = moved(2)
    t = lib.t
    params = make_params(t, c.chain, c, "lyapunov")
    params.z_max[:] = zmax.tolist()
    ctrl = t.ctrl()
    assert lib.setup(ctrl, params) == SMC_OK
    ctrl.z[:] = z0.tolist()
    assert lib.step(ctrl, make_input(t, c), c.dt, t.array()) == SMC_OK
    got = to_np(ctrl.z)
    assert got.tolist() == want.tolist(), (got, want, z0, S)


# ---------------------------------------------------------------------------------------
# the closed-loop RK4 step
# ---------------------------------------------------------------------------------------
@dataclass
class SimCase:
    c: Case
    actual: PlanarChain
    x: np.ndarray
    refs: list  # 3 x (q, qd, qdd) at t, t + dt/2, t + dt
    ds: list  # 3 disturbances
    tau_max: np.ndarray | None
    stage_size: float = 0.0  # max over stages of dt |k_i| (set by ref_sim)


def ref_sim(s: SimCase, reading: str):
    """One RK4 step of x = [q, qd, z]; returns (x_next, tau, tau_sw, S at stage 1, scales, S of all stages)."""
    c = s.c
    n = len(c.q)
    num0 = derive_dynamics(n).numeric(c.chain)
    numa = derive_dynamics(n).numeric(s.actual)

    def f(x, k):
        q, qd, z = x[:n], x[n : 2 * n], x[2 * n :]
        qr, qrd, qrdd = s.refs[k]
        tau, tau_sw, e, ed, sc = control(num0, reading, q, qd, qr, qrd, qrdd, z, c.kp, c.kv, s.tau_max)
        qdd = numa.forward_dynamics(q, qd, tau + s.ds[k])
        S = sliding(qdd, qrdd, e, ed, c.kp, c.kv)
        zdot = switching_rate(reading, sc["H0"], S, c.w)
        fd = fd_scale(numa, q, qd, tau + s.ds[k], qdd, sc["tau"])
        zs = np.abs(c.w) if reading == "lyapunov" else np.abs(sc["H0"]) @ np.abs(c.w)
        return np.concatenate([qd, qdd, zdot]), tau, tau_sw, S, {"sc": sc, "fd": fd, "zs": zs}

    dt = c.dt
    k1, tau, tau_sw, S1, m1 = f(s.x, 0)
    k2, _, _, S2, _ = f(s.x + dt / 2 * k1, 1)
    k3, _, _, S3, _ = f(s.x + dt / 2 * k2, 1)
    k4, _, _, S4, _ = f(s.x + dt * k3, 2)
    x_next = s.x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    s.stage_size = dt * max(np.max(np.abs(k)) for k in (k1, k2, k3, k4))
    ksum = (np.abs(k1) + 2 * np.abs(k2) + 2 * np.abs(k3) + np.abs(k4)) / 6
    xs = np.max(np.abs(s.x)) + dt * max(np.max(ksum), np.max(m1["fd"]), np.max(m1["zs"]))
    scales = {"x": np.array([xs]), "tau": m1["sc"]["tau"], "tau_sw": m1["sc"]["tau_sw"], "s": m1["sc"]["v"] + m1["fd"]}
    return x_next, tau, tau_sw, S1, scales, (S1, S2, S3, S4)


@functools.lru_cache(maxsize=None)
def make_sim_case(n: int, seed: int, precision: str, reading: str, saturate_joint0: bool = False) -> SimCase:
    """Random nominal and actual chains, state, stage references and disturbances; rejects
    draws with |S| < 0.05 at any stage (sgn(S) must not be decided by round-off), with S of
    one sign at some stage (see make_case), or where a stage moves the state by more than 0.5
    (a badly conditioned random arm for which dt = 0.01 is outside RK4's stable region: there
    round-off is amplified by the integrator, not by the library).  Cached: do not mutate."""
    salt = 0
    while True:
        salt += 1
        c = make_case(n, seed, precision, salt=100 + salt)
        c = replace(c, dt=float(rounded(0.01, precision)))
        rng = np.random.default_rng([n, seed, salt, 11])

        def u(lo, hi, rng=rng):
            return rounded(rng.uniform(lo, hi, n), precision)

        actual = make_random_chain(rng, n, g=c.chain.g, precision=precision)
        x = np.concatenate([c.q, c.qd, c.z])
        refs = [(u(-np.pi, np.pi), u(-2, 2), u(-3, 3)) for _ in range(3)]
        ds = [u(-1, 1) for _ in range(3)]
        s = SimCase(c, actual, x, refs, ds, None)
        if saturate_joint0:
            tau1 = ref_sim(s, reading)[1]
            tm = np.zeros(n)
            tm[0] = rounded(0.5 * abs(tau1[0]), precision)
            s.tau_max = tm
        S_all = ref_sim(s, reading)[5]
        if (
            s.stage_size < 0.5
            and min(np.min(np.abs(S)) for S in S_all) >= 0.05
            and all(np.any(S > 0) and np.any(S < 0) for S in S_all)
        ):
            return s


def call_sim(lib, s: SimCase, reading: str, params=None):
    """One lib.sim_step of the case (params: make_params of it unless given)."""
    t = lib.t
    n = t.n
    params = make_params(t, s.c.chain, s.c, reading, s.tau_max) if params is None else params
    plant = t.make_chain(s.actual)
    inp = t.sim_input()
    for k in range(3):
        inp.ref[k].q[:], inp.ref[k].qd[:], inp.ref[k].qdd[:] = (r.tolist() for r in s.refs[k])
        inp.d[k][:] = s.ds[k].tolist()
    x = t.sim_state()
    x.q[:], x.qd[:], x.z[:] = s.x[:n].tolist(), s.x[n : 2 * n].tolist(), s.x[2 * n :].tolist()
    out = t.sim_output()
    st = lib.sim_step(params, plant, inp, s.c.dt, x, out)
    return st, np.concatenate([to_np(x.q), to_np(x.qd), to_np(x.z)]), out


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("reading", READINGS)
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", NS)
def test_sim_step(libs, n, seed, reading, precision):
    """One RK4 step of the closed loop (nominal controller, different actual plant, disturbance)."""
    lib = libs.lib(n, precision)
    s = make_sim_case(n, seed, precision, reading)
    x_next, tau, tau_sw, S, sc, _ = ref_sim(s, reading)
    st, got, out = call_sim(lib, s, reading)
    assert st == SMC_OK
    assert_close(got, x_next, sc["x"], precision, n, "x_next")
    assert_close(to_np(out.tau), tau, sc["tau"], precision, n, "tau (stage 1)")
    assert_close(to_np(out.tau_sw), tau_sw, sc["tau_sw"], precision, n, "tau_sw (stage 1)")
    assert_close(to_np(out.s), S, sc["s"], precision, n, "S (stage 1)")
    # the step really moved (dt * rates are far above the tolerance)
    assert np.max(np.abs(x_next - s.x)) > 1e-3


@pytest.mark.parametrize("reading", READINGS)
@pytest.mark.parametrize("n", (2, 3))
def test_sim_step_saturated_and_stage_sensitive(libs, n, reading):
    """sim_step honours tau_max, and the result depends on each stage's reference and disturbance."""
    lib = libs.lib(n, "double")
    s = make_sim_case(n, 0, "double", reading, saturate_joint0=True)
    x_next, tau, _, _, sc, _ = ref_sim(s, reading)
    st, got, out = call_sim(lib, s, reading)
    assert st == SMC_OK
    assert abs(to_np(out.tau)[0]) == s.tau_max[0]
    assert_close(got, x_next, sc["x"], "double", n, "x_next (saturated)")
    assert_close(to_np(out.tau), tau, sc["tau"], "double", n, "tau (saturated)")
    # perturbing the t + dt/2 or t + dt stage data changes x_next: the stages are really used
    for k in (1, 2):
        s2 = replace(s, refs=list(s.refs), ds=list(s.ds))
        s2.ds[k] = s.ds[k] + 0.5
        st2, got2, _ = call_sim(lib, s2, reading)
        assert st2 == SMC_OK and np.max(np.abs(got2 - got)) > 1e-6, k


# ---------------------------------------------------------------------------------------
# invalid input: status codes, outputs and state untouched
# ---------------------------------------------------------------------------------------
SENTINEL = 12345.678


# (id, what to break, index, value, expected status): what smcN_step checks per call
STEP_BAD = [
    ("q-nan", "input.q", 0, math.nan, SMC_E_INPUT),
    ("qd-inf", "input.qd", -1, math.inf, SMC_E_INPUT),
    ("qdd-nan", "input.qdd", 0, math.nan, SMC_E_INPUT),
    ("qdd-minf", "input.qdd", -1, -math.inf, SMC_E_INPUT),
    ("qref-inf", "input.q_ref", 0, math.inf, SMC_E_INPUT),
    ("qdref-nan", "input.qd_ref", -1, math.nan, SMC_E_INPUT),
    ("qddref-minf", "input.qdd_ref", 0, -math.inf, SMC_E_INPUT),
    ("dt-zero", "dt", None, 0.0, SMC_E_DT),
    ("dt-neg", "dt", None, -1e-3, SMC_E_DT),
    ("dt-nan", "dt", None, math.nan, SMC_E_DT),
    ("dt-inf", "dt", None, math.inf, SMC_E_DT),
    ("z-nan", "ctrl.z", 0, math.nan, SMC_E_STATE),
    ("z-inf", "ctrl.z", -1, -math.inf, SMC_E_STATE),
    ("not-set-up", "ctrl.kernel", None, 0, SMC_E_STATE),
    ("kernel-garbage", "ctrl.kernel", None, 0x5A5A5A5A, SMC_E_STATE),
]

# what smcN_setup and smcN_update check, once
PARAM_BAD = [
    ("m-zero", "model.m", 0, 0.0, SMC_E_PARAM),
    ("m-neg", "model.m", -1, -1.0, SMC_E_PARAM),
    ("l-zero", "model.l", 0, 0.0, SMC_E_PARAM),
    ("l-neg", "model.l", -1, -0.5, SMC_E_PARAM),
    ("I-neg", "model.I", 0, -1e-3, SMC_E_PARAM),
    ("I-nan", "model.I", -1, math.nan, SMC_E_PARAM),
    ("lc-nan", "model.lc", 0, math.nan, SMC_E_PARAM),
    ("g-inf", "model.g", None, math.inf, SMC_E_PARAM),
    ("not-pd", "model.lc", None, None, SMC_E_NOT_PD),
    ("kp-nan", "kp", 0, math.nan, SMC_E_PARAM),
    ("kv-inf", "kv", -1, math.inf, SMC_E_PARAM),
    ("w-neg", "w", -1, -1.0, SMC_E_PARAM),
    ("w-nan", "w", 0, math.nan, SMC_E_PARAM),
    ("c-inf", "c", 0, math.inf, SMC_E_PARAM),
    ("phi-neg", "phi", 0, -1.0, SMC_E_PARAM),
    ("taumax-neg", "tau_max", 0, -1.0, SMC_E_PARAM),
    ("taumax-nan", "tau_max", -1, math.nan, SMC_E_PARAM),
    ("zmax-neg", "z_max", 0, -1.0, SMC_E_PARAM),
    ("freeze-2", "freeze_on_saturation", None, 2, SMC_E_PARAM),
    ("law-99", "law", None, 99, SMC_E_LAW),
    ("law-neg", "law", None, -1, SMC_E_LAW),
    ("switching-7", "switching", None, 7, SMC_E_SWITCHING),
    ("switching-3", "switching", None, 3, SMC_E_SWITCHING),
    ("switching-neg", "switching", None, -1, SMC_E_SWITCHING),
]


def _valid_step_setup(lib, precision):
    t = lib.t
    c = make_case(t.n, 0, precision)
    params = make_params(t, c.chain, c, "lyapunov")
    ctrl = t.ctrl()
    assert lib.setup(ctrl, params) == SMC_OK
    ctrl.z[:] = c.z.tolist()
    ctrl.s[:] = [1.5] * t.n
    ctrl.tau_sw[:] = [-2.5] * t.n
    ctrl.tau[:] = [3.5] * t.n
    return params, ctrl, make_input(t, c), c.dt


def _apply(objs, what, idx, value):
    """Set ``objs[...].field[idx] = value``; ``what`` is 'input.q', 'ctrl.z', 'model.m' or a params field."""
    head, _, field = what.partition(".")
    if field:
        obj = objs["params"].model if head == "model" else objs[head]
    else:
        obj, field = objs["params"], head
    if what == "model.lc" and value is None:  # a singular H0: massless, inertia-free tip
        obj.lc[-1], obj.I[-1] = 0.0, 0.0
    elif idx is None:
        setattr(obj, field, value)
    else:
        getattr(obj, field)[idx] = value


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("case", STEP_BAD, ids=[b[0] for b in STEP_BAD])
def test_step_rejects_bad_input(libs, case, precision):
    _, what, idx, value, code = case
    lib = libs.lib(2, precision)
    t = lib.t
    params, ctrl, inp, dt = _valid_step_setup(lib, precision)
    if what == "dt":
        dt = value
    else:
        _apply({"params": params, "ctrl": ctrl, "input": inp}, what, idx, value)
    tau = t.array(*([SENTINEL] * t.n))
    tau_before, state_before = raw(tau), raw(ctrl)
    st = lib.step(ctrl, inp, dt, tau)
    assert st == code, (st, lib.status_str(st))
    assert ctrl.status == code
    # smcN.h: "On an error the state is left as it was and smcN_step writes the SAFE TORQUE
    # to tau_out: the last valid torque" -- ctrl.tau, here 3.5 on every joint
    assert raw(tau) == raw(ctrl.tau) and to_np(tau).tolist() == [3.5] * t.n, "tau_out is not the safe torque"
    assert raw(tau) != tau_before
    status_off = type(ctrl).status.offset
    assert raw(ctrl)[:status_off] == state_before[:status_off], "ctrl (z, s, tau_sw, tau, pk) was written on an error"


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("law", ("smc-sat", "smc-tanh"))
def test_boundary_layer_laws_need_a_positive_phi(libs, law, precision):
    """sat(S/phi) and tanh(S/phi) need phi > 0 on every joint: setup refuses phi = 0 for them
    (SMC_E_PARAM) and accepts it for the laws that do not divide by phi."""
    from derive.codegen.clib import LAWS

    lib = libs.lib(2, precision)
    t = lib.t
    params, _, _, _ = _valid_step_setup(lib, precision)
    for value, want in ((0.0, SMC_E_PARAM), (0.05, SMC_OK)):
        p = t.params.from_buffer_copy(params)
        p.law = LAWS[law]
        p.phi[:] = [0.05] * t.n
        p.phi[1] = value
        assert lib.setup(t.ctrl(), p) == want, (law, value)
    p = t.params.from_buffer_copy(params)
    p.phi[1] = 0.0
    assert p.law == LAWS["dsmc"] and lib.setup(t.ctrl(), p) == SMC_OK


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("case", PARAM_BAD, ids=[b[0] for b in PARAM_BAD])
def test_setup_and_update_reject_bad_params(libs, case, precision):
    """setup and update refuse invalid params with the code, leave ctrl as it was (but for
    status), and the controller keeps stepping with its previous parameters."""
    _, what, idx, value, code = case
    lib = libs.lib(2, precision)
    t = lib.t
    params, ctrl, inp, dt = _valid_step_setup(lib, precision)
    bad = t.params.from_buffer_copy(params)
    _apply({"params": bad}, what, idx, value)
    off = type(ctrl).status.offset
    for fn in (lib.setup, lib.update):
        before = raw(ctrl)
        st = fn(ctrl, bad)
        assert st == code, (fn, st, lib.status_str(st))
        assert ctrl.status == code and raw(ctrl)[:off] == before[:off]
    fresh = t.ctrl()
    assert lib.setup(fresh, bad) == code and fresh.kernel == 0
    tau = t.array()
    assert lib.step(fresh, inp, dt, tau) == SMC_E_STATE, "a controller whose setup failed must not step"
    assert lib.step(ctrl, inp, dt, tau) == SMC_OK


@pytest.mark.parametrize("precision", PRECISIONS)
def test_step_safe_torque_sequence(libs, precision):
    """Error before any step: tau_out = 0; after a good step: the last valid torque, z held."""
    lib = libs.lib(3, precision)
    t = lib.t
    c = make_case(3, 2, precision)
    params = make_params(t, c.chain, c, "step3")
    state = t.ctrl()
    assert lib.setup(state, params) == SMC_OK
    good, bad = make_input(t, c), make_input(t, c)
    bad.qdd[1] = math.nan
    tau = t.array(*([SENTINEL] * 3))
    assert lib.step(state, bad, c.dt, tau) == SMC_E_INPUT
    assert to_np(tau).tolist() == [0.0] * 3 and to_np(state.z).tolist() == [0.0] * 3
    assert lib.step(state, good, c.dt, tau) == SMC_OK
    tau_good, after_good = to_np(tau), raw(state)
    assert np.max(np.abs(tau_good)) > 0
    tau2 = t.array(*([SENTINEL] * 3))
    assert lib.step(state, bad, c.dt, tau2) == SMC_E_INPUT
    assert to_np(tau2).tolist() == tau_good.tolist()
    off = type(state).status.offset
    assert raw(state)[:off] == after_good[:off]
    assert state.status == SMC_E_INPUT


@pytest.mark.parametrize("precision", PRECISIONS)
def test_step_overflow_is_nonfinite(libs, precision):
    """Finite but huge rates overflow inside the kernel: SMC_E_NONFINITE, the safe torque out,
    the state kept."""
    lib = libs.lib(2, precision)
    t = lib.t
    params, state, inp, dt = _valid_step_setup(lib, precision)
    inp.qd[0] = 1e200 if precision == "double" else 1e30
    tau = t.array(*([SENTINEL] * t.n))
    before = raw(state)
    assert lib.step(state, inp, dt, tau) == SMC_E_NONFINITE
    off = type(state).status.offset
    assert raw(tau) == raw(state.tau) and raw(state)[:off] == before[:off]


@pytest.mark.parametrize("precision", PRECISIONS)
def test_saturated_huge_but_finite_torques_are_valid(libs, precision):
    """Torques before saturation near the largest finite number, clamped by tau_max: step and
    sim_step both succeed with the limit (no sum over stages or joints that could overflow)."""
    lib = libs.lib(2, precision)
    t = lib.t
    big = 6e37 if precision == "float" else 1e306
    params, state, inp, dt = _valid_step_setup(lib, precision)
    params.kp[:] = [big] * t.n
    params.tau_max[:] = [10.0] * t.n
    assert lib.update(state, params) == SMC_OK
    inp.q[:] = [1.0] * t.n
    inp.q_ref[:] = [0.0] * t.n
    tau = t.array()
    assert lib.step(state, inp, dt, tau) == SMC_OK
    assert sorted(abs(x) for x in to_np(tau)) == [10.0] * t.n
    x, sin_, out = t.sim_state(), t.sim_input(), t.sim_output()
    x.q[:] = [1.0] * t.n
    assert lib.sim_step(params, params.model, sin_, dt, x, out) == SMC_OK
    assert sorted(abs(v) for v in to_np(out.tau)) == [10.0] * t.n
    assert np.all(np.isfinite(to_np(x.q))) and np.all(np.isfinite(to_np(x.qd)))


@pytest.mark.parametrize("precision", PRECISIONS)
def test_null_pointers(libs, precision):
    lib = libs.lib(2, precision)
    t = lib.t
    params, state, inp, dt = _valid_step_setup(lib, precision)
    tau = t.array()
    for fn in (lib.setup, lib.update):
        assert fn(None, params) == SMC_E_NULL
        before = raw(state)
        assert fn(state, None) == SMC_E_NULL
        assert state.status == SMC_E_NULL
        off = type(state).status.offset
        assert raw(state)[:off] == before[:off]
    assert lib.reset(None) == SMC_E_NULL
    z_before = raw(state.z)
    tau = t.array(*([SENTINEL] * t.n))
    assert lib.step(state, None, dt, tau) == SMC_E_NULL
    assert raw(tau) == raw(state.tau), "tau_out is not the safe torque (last valid torque)"
    assert state.status == SMC_E_NULL and raw(state.z) == z_before
    tau = t.array(*([SENTINEL] * t.n))
    assert lib.step(None, inp, dt, tau) == SMC_E_NULL
    assert to_np(tau).tolist() == [0.0] * t.n, "no controller: the safe torque is zero"
    assert lib.step(state, inp, dt, None) == SMC_E_NULL
    ch = params.model
    v = t.vec([0.1] * t.n)
    for fn in (lib.forward_dynamics, lib.inverse_dynamics):
        assert fn(None, v, v, v, tau) == SMC_E_NULL
        for k in range(4):
            args = [v, v, v, tau]
            args[k] = None
            assert fn(ch, *args) == SMC_E_NULL, (fn, k)
    x, sin_, out = t.sim_state(), t.sim_input(), t.sim_output()
    assert lib.sim_step(None, ch, sin_, dt, x, out) == SMC_E_NULL
    assert lib.sim_step(params, None, sin_, dt, x, out) == SMC_E_NULL
    assert lib.sim_step(params, ch, None, dt, x, out) == SMC_E_NULL
    assert lib.sim_step(params, ch, sin_, dt, None, out) == SMC_E_NULL
    # out may be NULL (documented)
    assert lib.sim_step(params, ch, sin_, dt, x, None) == SMC_OK


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("reading", READINGS)
def test_update_schedules_gains_and_keeps_z(libs, reading, precision):
    """update takes new gains, W, limits and model while z and the last outputs stay; the next
    step equals that of a controller set up with the new params and given the same z."""
    lib = libs.lib(3, precision)
    t = lib.t
    c = make_case(3, 1, precision)
    params = make_params(t, c.chain, c, reading)
    a = t.ctrl()
    assert lib.setup(a, params) == SMC_OK
    inp = make_input(t, c)
    tau = t.array()
    assert lib.step(a, inp, c.dt, tau) == SMC_OK
    z_kept, last = to_np(a.z), raw(a.tau)
    new = t.params.from_buffer_copy(params)
    new.kp[:] = (2.0 * c.kp).tolist()
    new.kv[:] = (0.5 * c.kv + 1.0).tolist()
    new.w[:] = (3.0 * c.w).tolist()
    new.model.m[0] = rounded([1.25 * c.chain.m[0]], precision)[0]
    assert lib.update(a, new) == SMC_OK
    assert to_np(a.z).tolist() == z_kept.tolist() and raw(a.tau) == last and a.status == SMC_OK
    b = t.ctrl()
    assert lib.setup(b, new) == SMC_OK
    b.z[:] = z_kept.tolist()
    ta, tb = t.array(), t.array()
    assert lib.step(a, inp, c.dt, ta) == SMC_OK and lib.step(b, inp, c.dt, tb) == SMC_OK
    assert raw(ta) == raw(tb) and raw(a.z) == raw(b.z) and raw(a.s) == raw(b.s)
    # and the update really changed the law's numbers
    assert np.max(np.abs(to_np(ta) - to_np(tau))) > 1e-3


@pytest.mark.parametrize("precision", PRECISIONS)
def test_update_refuses_another_law_or_reading(libs, precision):
    """z means something else in another law or reading: update refuses, ctrl untouched."""
    lib = libs.lib(2, precision)
    t = lib.t
    params, ctrl, inp, dt = _valid_step_setup(lib, precision)
    off = type(ctrl).status.offset
    for field, value, code in (
        ("switching", SWITCHING["step3"], SMC_E_SWITCHING),
        ("law", 1, SMC_E_LAW),
        ("law", 4, SMC_E_LAW),
    ):
        other = t.params.from_buffer_copy(params)
        setattr(other, field, value)
        before = raw(ctrl)
        assert lib.update(ctrl, other) == code, (field, value)
        assert raw(ctrl)[:off] == before[:off] and ctrl.status == code
        fresh = t.ctrl()
        assert lib.setup(fresh, other) == SMC_OK, "the params themselves are valid"


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("bad", ["m-zero", "not-pd"])
def test_update_validates_params_like_setup_before_comparing_law_and_reading(libs, bad, precision):
    """update validates params like setup first: params that are invalid (a bad field, or an
    H0(q = 0) that is not positive definite) and also of another law or reading give setup's
    code for them, not SMC_E_LAW / SMC_E_SWITCHING; ctrl untouched but for status."""
    _, what, idx, value, code = next(b for b in PARAM_BAD if b[0] == bad)
    lib = libs.lib(2, precision)
    t = lib.t
    params, ctrl, inp, dt = _valid_step_setup(lib, precision)
    off = type(ctrl).status.offset
    for field, value_other in (("switching", SWITCHING["step3"]), ("law", 1), ("law", 4)):
        other = t.params.from_buffer_copy(params)
        setattr(other, field, value_other)
        _apply({"params": other}, what, idx, value)
        assert lib.setup(t.ctrl(), other) == code, (bad, field)
        before = raw(ctrl)
        st = lib.update(ctrl, other)
        assert st == code, (bad, field, value_other, st, lib.status_str(st))
        assert raw(ctrl)[:off] == before[:off] and ctrl.status == code


@pytest.mark.parametrize("precision", PRECISIONS)
def test_reset(libs, precision):
    """reset zeroes z and the last outputs and keeps the parameters: the next step equals the
    first step after setup; a controller never set up is refused."""
    lib = libs.lib(2, precision)
    t = lib.t
    c = make_case(2, 1, precision)
    params = make_params(t, c.chain, c, "lyapunov")
    ctrl = t.ctrl()
    assert lib.setup(ctrl, params) == SMC_OK
    inp = make_input(t, c)
    first, again = t.array(), t.array()
    assert lib.step(ctrl, inp, c.dt, first) == SMC_OK
    assert lib.step(ctrl, inp, c.dt, again) == SMC_OK and raw(again) != raw(first)
    assert lib.reset(ctrl) == SMC_OK
    assert to_np(ctrl.z).tolist() == [0.0] * 2 and to_np(ctrl.tau).tolist() == [0.0] * 2
    assert lib.step(ctrl, inp, c.dt, again) == SMC_OK and raw(again) == raw(first)
    never = t.ctrl()
    assert lib.reset(never) == SMC_E_STATE and never.status == SMC_E_STATE


DYN_BAD = [
    ("q-nan", "q", 0, math.nan, SMC_E_INPUT),
    ("qd-inf", "qd", 1, math.inf, SMC_E_INPUT),
    ("third-nan", "third", 0, math.nan, SMC_E_INPUT),
    ("third-minf", "third", 1, -math.inf, SMC_E_INPUT),
    ("m-zero", "m", 0, 0.0, SMC_E_PARAM),
    ("m-neg", "m", 1, -2.0, SMC_E_PARAM),
    ("l-zero", "l", 1, 0.0, SMC_E_PARAM),
    ("I-neg", "I", 0, -1e-3, SMC_E_PARAM),
    ("lc-inf", "lc", 1, math.inf, SMC_E_PARAM),
    ("g-nan", "g", None, math.nan, SMC_E_PARAM),
]


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("func", ("forward_dynamics", "inverse_dynamics"))
@pytest.mark.parametrize("case", DYN_BAD, ids=[b[0] for b in DYN_BAD])
def test_dynamics_reject_bad_input(libs, case, func, precision):
    _, what, idx, value, code = case
    lib = libs.lib(2, precision)
    t = lib.t
    c = make_case(2, 0, precision)
    ch = t.make_chain(c.chain)
    vs = {"q": t.vec(c.q), "qd": t.vec(c.qd), "third": t.vec(c.qdd)}
    if what in vs:
        vs[what][idx] = value
    elif idx is None:
        setattr(ch, what, value)
    else:
        getattr(ch, what)[idx] = value
    out = t.array(*([SENTINEL] * t.n))
    before = raw(out)
    st = getattr(lib, func)(ch, vs["q"], vs["qd"], vs["third"], out)
    assert st == code, (st, lib.status_str(st))
    assert raw(out) == before


@pytest.mark.parametrize("precision", PRECISIONS)
def test_forward_dynamics_singular_inertia(libs, precision):
    """n = 1 with lc = 0 and I = 0 has H = 0; n = 2 with a massless-inertia tip (lc2 = I2 = 0)
    has a singular H: SMC_E_NOT_PD, qdd_out untouched (also through sim_step's plant)."""
    for n, chain in (
        (1, PlanarChain(l=[1.0], m=[1.0], lc=[0.0], I=[0.0], g=9.81)),
        (2, PlanarChain(l=[1.0, 0.5], m=[1.0, 0.5], lc=[0.5, 0.0], I=[0.1, 0.0], g=9.81)),
    ):
        lib = libs.lib(n, precision)
        t = lib.t
        out = t.array(*([SENTINEL] * n))
        before = raw(out)
        v = t.vec([0.3] * n)
        st = lib.forward_dynamics(t.make_chain(chain), v, v, v, out)
        assert st == SMC_E_NOT_PD, (n, st, lib.status_str(st))
        assert raw(out) == before
        # the inverse dynamics of that chain are still defined
        assert lib.inverse_dynamics(t.make_chain(chain), v, v, v, out) == SMC_OK
        # a closed-loop step with this plant
        c = make_case(n, 0, precision)
        params = make_params(t, c.chain, c, "lyapunov")
        x, sin_, so = t.sim_state(), t.sim_input(), t.sim_output()
        x.q[:] = [0.2] * n
        ctypes.memset(ctypes.addressof(so), 0x5A, ctypes.sizeof(so))
        bx, bo = raw(x), raw(so)
        assert lib.sim_step(params, t.make_chain(chain), sin_, c.dt, x, so) == SMC_E_NOT_PD
        assert raw(x) == bx and raw(so) == bo


SIM_BAD = [
    ("ref0-q-nan", ("ref", 0, "q"), 0, math.nan, SMC_E_INPUT),
    ("ref1-qd-inf", ("ref", 1, "qd"), 1, math.inf, SMC_E_INPUT),
    ("ref2-qdd-nan", ("ref", 2, "qdd"), 0, math.nan, SMC_E_INPUT),
    ("d0-nan", ("d", 0), 1, math.nan, SMC_E_INPUT),
    ("d2-inf", ("d", 2), 0, -math.inf, SMC_E_INPUT),
    ("x-q-nan", ("x", "q"), 0, math.nan, SMC_E_STATE),
    ("x-z-inf", ("x", "z"), 1, math.inf, SMC_E_STATE),
    ("dt-zero", ("dt",), None, 0.0, SMC_E_DT),
    ("dt-neg", ("dt",), None, -0.01, SMC_E_DT),
    ("dt-nan", ("dt",), None, math.nan, SMC_E_DT),
    ("plant-m-zero", ("plant", "m"), 0, 0.0, SMC_E_PARAM),
    ("plant-I-neg", ("plant", "I"), 1, -1.0, SMC_E_PARAM),
    ("model-l-neg", ("params", "model", "l"), 0, -1.0, SMC_E_PARAM),
    ("kp-nan", ("params", "kp"), 0, math.nan, SMC_E_PARAM),
    ("w-neg", ("params", "w"), 1, -0.5, SMC_E_PARAM),
    ("switching-7", ("params", "switching"), None, 7, SMC_E_SWITCHING),
]


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("case", SIM_BAD, ids=[b[0] for b in SIM_BAD])
def test_sim_step_rejects_bad_input(libs, case, precision):
    _, path, idx, value, code = case
    lib = libs.lib(2, precision)
    t = lib.t
    s = make_sim_case(2, 0, precision, "lyapunov")
    params = make_params(t, s.c.chain, s.c, "lyapunov")
    plant = t.make_chain(s.actual)
    inp = t.sim_input()
    for k in range(3):
        inp.ref[k].q[:], inp.ref[k].qd[:], inp.ref[k].qdd[:] = (r.tolist() for r in s.refs[k])
        inp.d[k][:] = s.ds[k].tolist()
    x = t.sim_state()
    x.q[:], x.qd[:], x.z[:] = s.x[:2].tolist(), s.x[2:4].tolist(), s.x[4:].tolist()
    dt = s.c.dt
    if path[0] == "dt":
        dt = value
    else:
        if path[0] == "ref":
            arr = getattr(inp.ref[path[1]], path[2])
        elif path[0] == "d":
            arr = inp.d[path[1]]
        elif path[0] == "x":
            arr = getattr(x, path[1])
        elif path[0] == "plant":
            arr = getattr(plant, path[1])
        elif len(path) == 3:
            arr = getattr(params.model, path[2])
        elif idx is None:
            setattr(params, path[1], value)
            arr = None
        else:
            arr = getattr(params, path[1])
        if arr is not None:
            arr[idx] = value
    out = t.sim_output()
    ctypes.memset(ctypes.addressof(out), 0x5A, ctypes.sizeof(out))
    bx, bo = raw(x), raw(out)
    st = lib.sim_step(params, plant, inp, dt, x, out)
    assert st == code, (st, lib.status_str(st))
    assert raw(x) == bx, "x was written on an error"
    assert raw(out) == bo, "out was written on an error"
