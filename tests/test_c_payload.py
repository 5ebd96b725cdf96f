"""smcN_chain_add_payload, the run-time payload merge of the generated C, compiled and run.

Compared with derive.model.payload.compose_payload (the merge a robot file's payload table gets
when it is read) field by field, and end to end: H and G from smcN_inverse_dynamics on the
merged chain equal those of the links plus the payload as a separate rigid body
(test_payload.bodies_H_G, numpy).  Also: the status codes leave the chain byte for byte as it
was, a zero payload is a bit-identical no-op, a payload off the link's axis is refused where
lcy is folded (and its merged chain by smcN_setup / smcN_update) and accepted with --no-fold,
and a controller takes the payload through smcN_update.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from test_payload import bodies_H_G
from test_regressor import general_chain

from conftest import SMC_E_FOLDED, SMC_E_NONFINITE, SMC_E_NULL, SMC_E_PARAM, SMC_OK, assert_rel_close, raw, rounded
from derive import PlanarChain
from derive.codegen.clib import SmcError
from derive.model.params import PARAM_LAYOUT
from derive.model.payload import compose_payload

FIELDS = tuple(name for name, *_ in PARAM_LAYOUT)
PAYLOAD_ARGS = ("mass", "x", "y", "I")


def add_payload(L):
    """The raw ``smcN_chain_add_payload`` of library ``L`` (conftest.Lib; its prototype set by
    derive.codegen.clib)."""
    return L.lib.fn("chain_add_payload")


def fields(ch) -> dict:
    """Every field of a ctypes smcN_chain as a tuple of floats (scalars as 1-tuples)."""
    out = {}
    for name in FIELDS:
        v = getattr(ch, name)
        out[name] = tuple(float(x) for x in v) if not isinstance(v, float) else (float(v),)
    return out


def chain_fields(c: PlanarChain) -> dict:
    """The same for a PlanarChain."""
    return {
        name: tuple(getattr(c, name)) if isinstance(getattr(c, name), tuple) else (float(getattr(c, name)),)
        for name in FIELDS
    }


def merged(L, chain, payload):
    """(status, the ctypes smcN_chain) of smcN_chain_add_payload on a fresh copy of ``chain``
    (the raw call: the error cases need the status and the chain as the call left it)."""
    ch = L.lib.types.make_chain(chain)
    st = add_payload(L)(ch, *(payload[k] for k in PAYLOAD_ARGS))
    return st, ch


def random_payload(rng, chain):
    """A payload of 0.05 to 3 kg, its centre from behind joint n to beyond the tip, off the axis."""
    return {
        "mass": float(rng.uniform(0.05, 3.0)),
        "x": float(rng.uniform(-0.5, 1.5) * chain.l[-1]),
        "y": float(rng.uniform(-0.3, 0.3)),
        "I": float(rng.uniform(0.0, 0.1)),
    }


def assert_matches_compose(got: dict, want: PlanarChain, rtol: float, what: str) -> None:
    """The last link's m, I within rtol of ``want`` (relative to each value) and its centre of
    mass (lc, lcy) within rtol of its distance from joint n; every other entry exactly equal."""
    exp = chain_fields(want)
    for name in FIELDS:
        a, e = got[name], exp[name]
        if name in ("m", "lc", "lcy", "I"):
            assert a[:-1] == e[:-1], f"{what}: {name}[:-1] changed: {a} != {e}"
            scale = abs(e[-1]) if name in ("m", "I") else float(np.hypot(exp["lc"][-1], exp["lcy"][-1]))
            assert abs(a[-1] - e[-1]) <= rtol * max(scale, 1e-300), f"{what}: {name}[-1] = {a[-1]!r} != {e[-1]!r}"
        else:
            assert a == e, f"{what}: {name} changed: {a} != {e}"


@pytest.mark.parametrize("seed", (0, 1, 2))
@pytest.mark.parametrize("n", (1, 2, 3))
def test_add_payload_matches_compose_payload(smc, n, seed):
    """On random general chains (lcy, offset, sense, gx) the C merge equals compose_payload
    within 1e-12 (relative) for random payloads, a payload of inertia alone, and two payloads
    merged one after the other; no other field moves."""
    L = smc.lib(n, fold=False)
    rng = np.random.default_rng(6200 + 10 * n + seed)
    chain = general_chain(rng, n)
    payloads = [random_payload(rng, chain) for _ in range(4)]
    payloads.append({"mass": 0.0, "x": 0.7, "y": -0.2, "I": float(rng.uniform(0.01, 0.1))})  # inertia alone
    for k, pl in enumerate(payloads):
        st, ch = merged(L, chain, pl)
        assert st == SMC_OK, (k, L.status_str(st))
        want = compose_payload(chain, pl)
        assert want is not chain
        assert_matches_compose(fields(ch), want, 1e-12, f"n={n} payload {k}")
        assert fields(ch) != chain_fields(chain)
    first, second = payloads[0], payloads[1]
    st, ch = merged(L, chain, first)
    assert st == SMC_OK and add_payload(L)(ch, *(second[k] for k in PAYLOAD_ARGS)) == SMC_OK
    assert_matches_compose(
        fields(ch), compose_payload(compose_payload(chain, first), second), 1e-12, f"n={n} two payloads"
    )


def test_library_wrapper_merges_a_copy_and_raises_on_refusal(smc):
    """derive.codegen.clib's ``chain_add_payload``: the merged copy equals compose_payload, the
    chain passed in is not modified, a negative mass raises SmcError with SMC_E_PARAM."""
    L = smc.lib(2, fold=False)
    rng = np.random.default_rng(6298)
    chain = general_chain(rng, 2)
    pl = random_payload(rng, chain)
    src = L.lib.types.make_chain(chain)
    before = bytes(src)
    got = L.lib.chain_add_payload(src, pl["mass"], pl["x"], pl["y"], pl["I"])
    assert bytes(src) == before
    assert_matches_compose(fields(got), compose_payload(chain, pl), 1e-12, "wrapper")
    with pytest.raises(SmcError) as exc:
        L.lib.chain_add_payload(chain, -1.0, 0.0, 0.0, 0.0)
    assert exc.value.code == SMC_E_PARAM


def test_add_payload_float(smc):
    """In float (SMC_REAL_FLOAT) the merge agrees with the double-precision compose_payload on
    the float-rounded inputs within 1e-6 relative (about eight float ulps)."""
    L = smc.lib(2, "float", fold=False)
    rng = np.random.default_rng(6299)
    base = general_chain(rng, 2)
    chain = PlanarChain(
        **{
            k: (tuple(rounded(v, "float")) if isinstance(v, tuple) else float(np.float32(v)))
            for k, v in ((f, getattr(base, f)) for f in FIELDS)
        }
    )
    for k in range(6):
        pl = {key: float(np.float32(v)) for key, v in random_payload(rng, chain).items()}
        st, ch = merged(L, chain, pl)
        assert st == SMC_OK, L.status_str(st)
        assert_matches_compose(fields(ch), compose_payload(chain, pl), 1e-6, f"float payload {k}")


@pytest.mark.parametrize("fold", (True, False))
def test_zero_payload_is_bit_identical(smc, fold):
    """mass = inertia = 0 (also -0.0, with any finite x, y) returns SMC_OK and leaves every byte
    of the chain as it was (compose_payload returns the chain itself)."""
    L = smc.lib(2, fold=fold)
    ch = L.lib.chain()  # the default plant
    ch.m[1], ch.lc[1], ch.I[1] = 1.2345678901234567, 0.1 + 0.2, 1.0 / 3.0
    before = raw(ch)
    f = add_payload(L)
    for mass, x, y, inertia in ((0.0, 0.0, 0.0, 0.0), (-0.0, 1.5, 0.3, -0.0), (0.0, -2.0, 0.0, 0.0)):
        assert f(ch, mass, x, y, inertia) == SMC_OK
        assert raw(ch) == before, (mass, x, y, inertia)
    pc = PlanarChain.paper_actual()
    assert compose_payload(pc, {"mass": 0.0, "x": 1.5, "y": 0.3, "I": 0.0}) is pc


def test_add_payload_errors_leave_the_chain(smc):
    """NULL, non-finite or negative arguments, an invalid chain and an overflowing merge give
    their codes, and the chain keeps every byte; the same chain then merges."""
    L = smc.lib(3, fold=False)
    f = add_payload(L)
    rng = np.random.default_rng(6301)
    chain = general_chain(rng, 3)
    good = (0.5, 0.4, 0.05, 0.01)
    assert f(None, *good) == SMC_E_NULL
    cases = []
    for i in range(4):
        for bad in (np.nan, np.inf, -np.inf):
            args = list(good)
            args[i] = bad
            cases.append((tuple(args), SMC_E_PARAM))
    cases += [
        ((-0.5, 0.4, 0.05, 0.01), SMC_E_PARAM),
        ((0.5, 0.4, 0.05, -0.01), SMC_E_PARAM),
        ((-1e-300, 0.4, 0.05, 0.0), SMC_E_PARAM),
        ((1e300, 1e300, 0.0, 0.0), SMC_E_NONFINITE),  # m lc + mass x overflows
        ((1e300, 1e10, 0.0, 0.0), SMC_E_NONFINITE),  # mass (x - lc')^2 overflows
        ((1e-3, 1e160, 0.0, 0.0), SMC_E_NONFINITE),
    ]  # (x - lc')^2 overflows
    ch = L.lib.types.make_chain(chain)
    before = raw(ch)
    for args, code in cases:
        assert f(ch, *args) == code, (args, L.status_str(f(ch, *args)))
        assert raw(ch) == before, args
    for field, k, value in (
        ("m", 2, 0.0),
        ("m", 0, -1.0),
        ("I", 2, -1e-3),
        ("lc", 2, np.nan),
        ("lcy", 2, np.inf),
        ("sense", 1, 0.5),
        ("l", 0, 0.0),
    ):
        bad = L.lib.types.make_chain(chain)
        getattr(bad, field)[k] = value
        b0 = raw(bad)
        assert f(bad, *good) == SMC_E_PARAM, (field, k)
        assert f(bad, 0.0, 0.0, 0.0, 0.0) == SMC_E_PARAM, (field, k)  # checked even with no payload
        assert raw(bad) == b0, (field, k)
    huge = L.lib.types.make_chain(chain)  # a huge but finite result is no overflow
    assert f(huge, 1.0, 0.0, 0.0, 1.7e308) == SMC_OK and 1.7e308 <= huge.I[2] < np.inf
    assert f(ch, *good) == SMC_OK and raw(ch) != before


def test_off_axis_payload_and_folded_lcy(smc):
    """Where lcy is folded (the paper-link default library), a payload with y != 0 is refused
    with SMC_E_FOLDED and the chain kept; its merged chain (from the --no-fold library, equal to
    compose_payload) is refused by smcN_setup and smcN_update there and accepted by the
    --no-fold library's.  y = 0 merges in both, to the same numbers."""
    Lf, Ln = smc.lib(2, fold=True), smc.lib(2, fold=False)
    assert "#define SMC2_FOLDED_LCY 1" in (Lf.lib.folder / "smc2.h").read_text()
    assert "#define SMC2_FOLDED_LCY 0" in (Ln.lib.folder / "smc2.h").read_text()
    nominal = PlanarChain.paper_nominal()
    off, on = {"mass": 0.4, "x": 0.9, "y": 0.06, "I": 0.002}, {"mass": 0.4, "x": 0.9, "y": 0.0, "I": 0.002}
    ch = Lf.lib.types.make_chain(nominal)
    before = raw(ch)
    assert add_payload(Lf)(ch, *(off[k] for k in PAYLOAD_ARGS)) == SMC_E_FOLDED
    assert raw(ch) == before
    st, merged_n = merged(Ln, nominal, off)
    assert st == SMC_OK
    assert_matches_compose(fields(merged_n), compose_payload(nominal, off), 1e-12, "off-axis, --no-fold")
    assert fields(merged_n)["lcy"][-1] != 0.0
    model = compose_payload(nominal, off)
    for L, code in ((Lf, SMC_E_FOLDED), (Ln, SMC_OK)):
        t = L.t
        params = L.lib.params(model=model)
        ctrl = t.ctrl()
        assert L.setup(ctrl, params) == code, L.status_str(L.setup(ctrl, params))
        ctrl = t.ctrl()
        assert L.setup(ctrl, L.lib.params()) == SMC_OK
        c0, off = raw(ctrl), t.ctrl.status.offset
        assert L.update(ctrl, params) == code
        if code != SMC_OK:  # all but ctrl.status as it was
            assert raw(ctrl)[:off] == c0[:off] and ctrl.status == code
    for L in (Lf, Ln):
        st, ch = merged(L, nominal, on)
        assert st == SMC_OK
        assert_matches_compose(fields(ch), compose_payload(nominal, on), 1e-12, "on-axis")


@pytest.mark.parametrize("seed", (0, 1))
@pytest.mark.parametrize("n", (1, 2, 3))
def test_merged_chain_dynamics_equal_payload_as_body(smc, n, seed):
    """End to end: H(q) (columns tau(q, 0, e_j) - G) and G(q) = tau(q, 0, 0) from
    smcN_inverse_dynamics on the chain merged in C equal those of the links plus the payload as
    a separate rigid body (numpy, 1e-12 of the largest entry), and differ from the links'."""
    L = smc.lib(n, fold=False)
    rng = np.random.default_rng(6400 + 10 * n + seed)
    chain = general_chain(rng, n)
    payload = random_payload(rng, chain)
    st, ch = merged(L, chain, payload)
    assert st == SMC_OK
    zero = np.zeros(n)
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, n)
        H_ref, G_ref = bodies_H_G(chain, payload, q)
        G = L.lib.inverse_dynamics(ch, q, zero, zero)
        H = np.column_stack([L.lib.inverse_dynamics(ch, q, zero, e) - G for e in np.eye(n)])
        assert_rel_close(G, G_ref, 1e-12, f"G n={n}")
        assert_rel_close(H, H_ref, 1e-12, f"H n={n}")
        H_links, _ = bodies_H_G(chain, {"mass": 0.0, "x": 0.0, "y": 0.0, "I": 0.0}, q)
        assert np.max(np.abs(H - H_links)) > 1e-3 * np.max(np.abs(H_ref))


def test_controller_takes_payload_through_update(smc):
    """The documented firmware sequence: merge into a copy of params.model, smcN_update; the
    next steps equal (1e-12) those of a controller updated with compose_payload's chain, and
    differ from the steps without the payload; z is kept through the update."""
    L = smc.lib(3, fold=False)
    rng = np.random.default_rng(6500)
    chain = general_chain(rng, 3)
    payload = random_payload(rng, chain)
    params = L.lib.params(model=chain)
    held = L.lib.params(base=params)
    assert add_payload(L)(ctypes.byref(held.model), *(payload[k] for k in PAYLOAD_ARGS)) == SMC_OK
    ref = L.lib.params(base=params, model=compose_payload(chain, payload))
    inputs = [tuple(rng.uniform(-1.0, 1.0, 3) for _ in range(6)) for _ in range(5)]
    runs = {}
    for name, later in (("c", held), ("python", ref), ("none", params)):
        ctl = L.lib.controller(params)
        taus = [ctl.step(*inputs[0], 1e-3)]
        z0 = ctl.z
        assert np.any(z0 != 0.0)
        ctl.update(later)
        assert np.array_equal(ctl.z, z0)
        taus += [ctl.step(*inp, 1e-3) for inp in inputs[1:]]
        runs[name] = np.array(taus)
    assert np.array_equal(runs["c"][0], runs["none"][0])
    assert_rel_close(runs["c"], runs["python"], 1e-12, "steps after the update")
    assert np.max(np.abs(runs["c"][1:] - runs["none"][1:])) > 1e-3 * np.max(np.abs(runs["none"][1:]))
