"""Shared helpers for the foundation tests: random chains, random states, tolerances.

The repository root is put on ``sys.path`` so that ``import derive`` works whether or not
the package is installed (``make test`` installs it editable; a bare ``pytest`` may not).

Compile helpers shared by the tests of the generated C library: :class:`Builder` generates
``n{N}/`` into a pytest temporary folder (once per n and per session) and compiles it into
shared libraries (once per n and precision); :class:`Lib` gives the tests the raw C functions
of ``derive.load_library``; the session-wide ``smc`` fixture hands out the one Builder.
"""

from __future__ import annotations

import ctypes
import functools
import os
import re
import shutil
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

# One BLAS thread per process, set before numpy loads (the xdist workers inherit it): the suite's
# matrices are small, and OpenBLAS's threads on a machine whose cores the workers already fill
# turn a 1,200 x 15 SVD from 0.25 ms into 36 ms (measured here under make test's load).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import sympy as sp  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from derive import PlanarChain, derive_dynamics, load_library  # noqa: E402
from derive.atomic import exclusive  # noqa: E402
from derive.codegen.clib import Library  # noqa: E402
from derive.codegen.config import GenerateConfig, default_robot  # noqa: E402
from derive.codegen.render import generate  # noqa: E402
from derive.codegen.status import STATUS  # noqa: E402
from derive.model.laws import READING_VALUES  # noqa: E402


def make_random_chain(
    rng: np.random.Generator, n: int, g: float | None = 9.81, precision: str = "double"
) -> PlanarChain:
    """A random, physically valid n-link chain.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness.
    n : int
        Number of links.
    g : float or None
        Gravity; None draws it from [0, 20].
    precision : {"double", "float"}
        In float, every number is rounded to float first, so that it is representable in
        the library's precision.

    Returns
    -------
    PlanarChain
        l in [0.3, 1.5], m in [0.2, 3], lc in [0.05 l, 0.95 l], I in [0.01, 0.3] m l^2.
    """
    l = rng.uniform(0.3, 1.5, n)
    m = rng.uniform(0.2, 3.0, n)
    lc = rng.uniform(0.05, 0.95, n) * l
    I = rng.uniform(0.01, 0.3, n) * m * l * l
    gg = float(rng.uniform(0.0, 20.0)) if g is None else float(g)
    r = {"double": np.float64, "float": np.float32}[precision]

    def f(x):
        return [float(v) for v in np.asarray(x, dtype=r)]

    return PlanarChain(l=f(l), m=f(m), lc=f(lc), I=f(I), g=float(r(gg)))


def make_random_state(rng: np.random.Generator, n: int, scale: float = 2.0):
    """Random (q, qd, qdd), each of shape (n,): q in [-pi, pi], rates in [-scale, scale]."""
    q = rng.uniform(-np.pi, np.pi, n)
    qd = rng.uniform(-scale, scale, n)
    qdd = rng.uniform(-scale, scale, n)
    return q, qd, qdd


@functools.lru_cache(maxsize=None)
def tau_program(n: int):
    """The model's O(n) tau program, inlined and lambdified, as ``f(q, qd, v, p) -> tau`` (what
    several tests hold the dense H, M, G and other engines against)."""
    prog = derive_dynamics(n).tau_program()
    args = [prog.inputs["q"], prog.inputs["qd"], prog.inputs["v"], prog.inputs["p"]]
    f = sp.lambdify(args, list(prog.inline()), modules="numpy", cse=True)
    return lambda q, qd, v, p: np.array(f(list(q), list(qd), list(v), list(p)), dtype=float).reshape(n)


def assert_rel_close(actual, expected, rtol: float, what: str = "") -> None:
    """Assert ``|actual - expected| <= rtol * max(|expected|_max, 1e-300)`` entrywise.

    The tolerance is relative to the largest entry of ``expected`` (a norm-wise relative
    error), so that entries that are exactly zero in one route and 1e-17 in another pass.
    """
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    scale = max(float(np.max(np.abs(expected))) if expected.size else 0.0, 1e-300)
    err = float(np.max(np.abs(actual - expected))) if expected.size else 0.0
    assert err <= rtol * scale, f"{what}: max abs error {err:.3e} > {rtol:.1e} * {scale:.3e}"


# ---------------------------------------------------------------------------------------
# compiled generated libraries
# ---------------------------------------------------------------------------------------
PRECISIONS = ("double", "float")
WARN = ["-Wall", "-Wextra", "-Werror", "-pedantic", "-Wshadow", "-Wdouble-promotion", "-Wfloat-conversion"]
ARM_FLAGS = [
    "-mcpu=cortex-m4",
    "-mthumb",
    "-mfpu=fpv4-sp-d16",
    "-mfloat-abi=hard",
    "-Os",
    "-std=c99",
    "-DSMC_REAL_FLOAT",
]
SHARED_FLAGS = ["-shared", "-fPIC", "-O2", "-std=c99"]
# ASan + UBSan for the sanitizer runs (test_sanitizers, test_hostile_numbers): every check, at
# -O0, which compiles the kernels' long straight-line code 2.5x faster than -O1 (the engine's
# program: 4.3 s instead of 10.6 s); the runs themselves are short (the fuzzer, which wants speed,
# stays at -O1: test_fuzz.py).  One check is weaker at -O0: GCC's object-size check needs the
# optimiser's size information (ASan's bounds checks cover the same accesses)
SANITIZE = ["-g", "-O0", "-fno-omit-frame-pointer", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]

# status codes of runtime_c/smc_runtime.h (derive/codegen/status.py's table, which the runtime's
# enum is rendered from: tests/test_docs.py)
SMC_OK = STATUS["SMC_OK"]
SMC_E_NULL = STATUS["SMC_E_NULL"]
SMC_E_DT = STATUS["SMC_E_DT"]
SMC_E_INPUT = STATUS["SMC_E_INPUT"]
SMC_E_PARAM = STATUS["SMC_E_PARAM"]
SMC_E_SWITCHING = STATUS["SMC_E_SWITCHING"]
SMC_E_NOT_PD = STATUS["SMC_E_NOT_PD"]
SMC_E_STATE = STATUS["SMC_E_STATE"]
SMC_E_NONFINITE = STATUS["SMC_E_NONFINITE"]
SMC_E_LAW = STATUS["SMC_E_LAW"]
SMC_E_SPECIALIZED = STATUS["SMC_E_SPECIALIZED"]
SMC_E_FOLDED = STATUS["SMC_E_FOLDED"]
SMC_E_JUMP = STATUS["SMC_E_JUMP"]
SWITCHING = dict(READING_VALUES)

EPS = {"double": float(np.finfo(np.float64).eps), "float": float(np.finfo(np.float32).eps)}
NP_REAL = {"double": np.float64, "float": np.float32}


def precision_flags(precision: str) -> list:
    if precision not in PRECISIONS:
        raise ValueError(precision)
    return ["-DSMC_REAL_FLOAT"] if precision == "float" else []


def run(cmd, cwd=None, timeout=600, env=None) -> subprocess.CompletedProcess:
    """Run a command, capturing text output (never raises on a non-zero status)."""
    return subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


def check(proc: subprocess.CompletedProcess, what: str = "") -> subprocess.CompletedProcess:
    assert proc.returncode == 0, (
        f"{what}: exit {proc.returncode}\n$ {' '.join(proc.args)}\n"
        f"--- stdout\n{proc.stdout[-4000:]}\n--- stderr\n{proc.stderr[-4000:]}"
    )
    return proc


def sources(gen: Path, n: int) -> list:
    """The library's C sources (without the example)."""
    return [gen / f"smc{n}.c", gen / f"smc{n}_kernels.c", gen / "smc_runtime.c"]


# ---------------------------------------------------------------------------------------
# the ctypes layer: derive.load_library (derive/codegen/clib.py)
# ---------------------------------------------------------------------------------------
#: structs the tests use, with the fields they need (the header may carry more)
STRUCTS = {
    "chain": ("l", "m", "lc", "I", "g", "gx", "lcy", "offset", "sense"),
    "params": ("model", "kp", "kv", "w", "tau_max", "switching"),
    "ctrl": ("z", "s", "tau_sw", "tau", "status"),
    "input": ("q", "qd", "qdd", "q_ref", "qd_ref", "qdd_ref"),
    "reference": ("q", "qd", "qdd"),
    "sim_state": ("q", "qd", "z"),
    "sim_input": ("ref", "d"),
    "sim_output": ("tau", "tau_sw", "s"),
}


def to_np(arr) -> np.ndarray:
    """A ctypes real array as a float64 numpy array."""
    return np.array(list(arr), dtype=float)


def raw(obj) -> bytes:
    """The bytes of a ctypes object (for 'left untouched' comparisons)."""
    return ctypes.string_at(ctypes.addressof(obj), ctypes.sizeof(obj))


class Lib:
    """The raw C functions of a :class:`derive.codegen.clib.Library` under short names
    (``setup``, ``step``, ...), with its types as ``t`` and the library as ``lib``."""

    def __init__(self, library: Library):
        self.lib = library
        self.n, self.precision, self.path = library.n, library.precision, library.path
        self.t = library.types
        missing = [
            f"{s}.{f}"
            for s, fs in STRUCTS.items()
            for f in fs
            if s not in self.t.decl or f not in [x[0] for x in self.t.decl[s]]
        ]
        assert not missing, f"the header lacks {missing}"
        for name in (
            "setup",
            "step",
            "update",
            "reset",
            "forward_dynamics",
            "inverse_dynamics",
            "sim_step",
            "params_default",
            "plant_default",
        ):
            setattr(self, name, library.fn(name))
        self.status_str = library.c.smc_status_str
        self.switching_str = library.c.smc_switching_str
        self.sizeof_real = library.sizeof_real
        self.c_layout = library.c_layout
        m = re.search(r"#define SMC_STATUS_COUNT (\d+)", (library.folder / "smc_runtime.h").read_text())
        assert m, "smc_runtime.h: no SMC_STATUS_COUNT"
        self.status_count = int(m.group(1))


# ---------------------------------------------------------------------------------------
# session caches
# ---------------------------------------------------------------------------------------
class Builder:
    """Generations (per n; once per run, shared by the xdist workers under ``shared``) and
    shared libraries (per n, precision; compiled once per content by derive.load_library's
    cache) under one base folder per worker."""

    def __init__(self, base: Path, shared: Path | None = None):
        self.base = Path(base)
        self.shared = Path(shared) if shared is not None else self.base
        self._lock = threading.RLock()
        self._key_locks: dict = {}
        self._gen: dict = {}
        self._lib: dict = {}
        self._objs: dict = {}

    def _key_lock(self, key) -> threading.Lock:
        with self._lock:
            return self._key_locks.setdefault(key, threading.Lock())

    def gen(self, n: int, specialize: bool = False, fold: bool = True) -> Path:
        """``generate(GenerateConfig(n, default_robot(n), specialize=..., fold=...),
        base/gen[-specialized][-nofold])``, once; returns ``.../n{N}``.  The default robots hold
        the paper's link, so with ``fold`` the general link's fields are constants (and the
        library refuses other values in them); ``fold=False`` serves any chain."""
        key = (n, specialize, fold)
        with self._key_lock(("gen",) + key):
            if key not in self._gen:
                root = self.shared / ("gen" + ("-specialized" if specialize else "") + ("" if fold else "-nofold"))
                locks = self.shared / "locks"
                locks.mkdir(parents=True, exist_ok=True)
                # once per run: the xdist workers share the folder (the generator swaps n{N}/ in
                # whole, and its output is deterministic), one generator per n at a time
                with exclusive(locks / f"{root.name}-n{n}"):
                    gen = root / f"n{n}"
                    if not (gen / f"smc{n}.h").is_file():
                        gen = generate(GenerateConfig(n, default_robot(n), specialize=specialize, fold=fold), root)
                self._gen[key] = gen
            return self._gen[key]

    def lib(self, n: int, precision: str = "double", specialize: bool = False, fold: bool = True) -> Lib:
        """Shared library of n links (derive.load_library: cc -shared -fPIC -O2 -std=c99
        [-DSMC_REAL_FLOAT], cached by content), loaded."""
        key = (n, precision, specialize, fold)
        with self._key_lock(("lib",) + key):
            if key not in self._lib:
                self._lib[key] = Lib(load_library(self.gen(n, specialize, fold), precision))
            return self._lib[key]

    def prebuild(self, keys, workers: int = 2) -> None:
        """Generate (in order, in this thread) and compile (in parallel) the libraries ``keys``."""
        keys = list(keys)
        for n, _ in keys:
            self.gen(n)
        with ThreadPoolExecutor(max_workers=workers) as ex:
            for f in [ex.submit(self.lib, n, p) for n, p in keys]:
                f.result()

    def compile_many(self, jobs: dict, workers: int = 2) -> dict:
        """Run {key: argv} in parallel; returns {key: CompletedProcess}."""
        with ThreadPoolExecutor(max_workers=workers) as ex:
            futs = {k: ex.submit(run, argv) for k, argv in jobs.items()}
            return {k: f.result() for k, f in futs.items()}

    def copy_gen(self, n: int, name: str) -> Path:
        """A private copy of the generated folder (for builds that write into it)."""
        dst = self.base / "copies" / name
        if dst.exists():
            shutil.rmtree(dst)
        shutil.copytree(self.gen(n), dst)
        return dst


_BUILDER: Builder | None = None
_BUILDER_LOCK = threading.Lock()


def builder(tmp_path_factory) -> Builder:
    global _BUILDER
    with _BUILDER_LOCK:
        if _BUILDER is None:
            # under xdist each worker has its own base temp; their parent is the run's
            base = tmp_path_factory.getbasetemp()
            shared = base.parent / "smcgen-shared" if os.environ.get("PYTEST_XDIST_WORKER") else None
            _BUILDER = Builder(tmp_path_factory.mktemp("smcgen-c"), shared)
        return _BUILDER


@pytest.fixture(scope="session")
def smc(tmp_path_factory) -> Builder:
    """Session-wide :class:`Builder` (generations and compilations cached per n)."""
    return builder(tmp_path_factory)


# ---------------------------------------------------------------------------------------
# random inputs
# ---------------------------------------------------------------------------------------
def rounded(x, precision: str) -> np.ndarray:
    """x rounded to the library's precision, back in float64."""
    return np.asarray(np.asarray(x, dtype=float).astype(NP_REAL[precision]), dtype=float)


# ---------------------------------------------------------------------------------------
# distribution over xdist workers (make test: --dist loadgroup)
# ---------------------------------------------------------------------------------------
HEAVY_MARKS = ("slow", "fuzz", "cross", "mujoco")


def _process_cache_group(item) -> str | None:
    """The worker group of a test whose module caches builds in the process (a module-level
    ``PROCESS_CACHE``): ``True`` keeps all its tests on one worker; a parameter name (``"n"``)
    keeps together the tests with the same value of it (the cache is keyed by it), so that the
    build is made by one worker only, yet different n may run on different workers."""
    key = getattr(getattr(item, "module", None), "PROCESS_CACHE", None)
    if key is None:
        return None
    name = item.nodeid.split("::", 1)[0]
    params = getattr(getattr(item, "callspec", None), "params", {})
    if isinstance(key, str) and key in params:
        return f"{name}[{key}={params[key]}]"
    return name


def pytest_collection_modifyitems(config, items):
    """Keep on one worker the tests of a module that share a module- or class-scoped fixture
    (a build, a report, a study: made once per worker that runs them), and let every other test
    go to whichever worker is free, so that no worker is left with one long file at the end.
    A module whose builds are cached in the process says so (``PROCESS_CACHE``, see
    :func:`_process_cache_group`): its tests are kept together the same way.

    The modules that hold a test marked slow, fuzz, cross or mujoco run first (in collection
    order otherwise): the long pieces are handed out while the short ones can still fill the
    gaps, so both workers finish close together."""
    heavy = {item.nodeid.split("::", 1)[0] for item in items if any(item.get_closest_marker(m) for m in HEAVY_MARKS)}
    items.sort(key=lambda item: item.nodeid.split("::", 1)[0] not in heavy)  # stable: collection order kept
    for item in items:
        group = _process_cache_group(item)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
            continue
        info = getattr(item, "_fixtureinfo", None)
        if info is None:
            continue
        shared = [
            d for defs in info.name2fixturedefs.values() for d in defs if d.scope in ("module", "class") and d.baseid
        ]
        if shared:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::", 1)[0]))
