"""A generated C library in Python: compile (cached), load with ctypes, call with numpy.

:func:`load_library` turns a folder written by ``smcgen generate`` into a
:class:`Library`::

    from derive import PlanarChain, load_library
    lib = load_library("generated/n2")
    tau = lib.inverse_dynamics(PlanarChain.paper_nominal(), q, qd, qdd)   # ndarray
    ctl = lib.controller()                       # smcN_setup with the default params
    tau = ctl.step(q, qd, qdd, q_ref, qd_ref, qdd_ref, dt=1e-3)

The shared library is built with the system C compiler (``$CC``, else ``cc``) into
``derive.resources.cache_dir("lib")``, keyed by a hash of the folder's sources, the
precision and the flags, so the same folder is compiled once.  The ctypes structures are
built from the library's own self-description (``smcN_describe()``, compiled into it: every
struct's fields with their types and dimensions, and sizeof/offsetof as the compiler computed
them), and checked against those numbers when the library is loaded; so are the values of
``smc_law``/``smc_switching`` against :mod:`derive.model.laws`.  No header is parsed.  A call
that returns an error status raises :class:`SmcError` with the code and the text of
``smc_status_str``.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any, Iterable, Sequence, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..atomic import exclusive
from ..model.chain import PlanarChain
from ..model.laws import ESTIMATOR_NAMES, LAW_VALUES, READING_VALUES
from ..model.params import PARAM_LAYOUT
from ..resources import cache_dir

# STATUS: the status codes of smc_runtime.h by enumerator (``STATUS["SMC_E_PARAM"] == 4``;
# derive/codegen/status.py's table, re-exported)
from .status import STATUS, STATUS_NAMES

#: a float array (annotations)
FloatArray = NDArray[np.float64]

__all__ = [
    "load_library",
    "Library",
    "Controller",
    "Estimator",
    "SmcError",
    "LAWS",
    "READINGS",
    "ESTIMATOR_METHODS",
    "STATUS",
]

PRECISIONS = ("double", "float")
FLAGS = ("-shared", "-fPIC", "-O2", "-std=c99")
#: smc_law and smc_switching of smc_runtime.h, by the names the CLI uses (derive/model/laws.py's
#: tables; a library whose compiled values differ is refused at load)
LAWS: dict[str, int] = dict(LAW_VALUES)
READINGS: dict[str, int] = dict(READING_VALUES)
#: smc_estimator_method of smc_runtime.h (derive/model/laws.py's table)
ESTIMATOR_METHODS: dict[str, int] = {name: k for k, name in enumerate(ESTIMATOR_NAMES)}


class SmcError(RuntimeError):
    """A generated-library call returned an error status.

    Attributes
    ----------
    code : int
        The smc_status code (1 ...).
    name : str
        Its enumerator (``SMC_E_PARAM``; :data:`STATUS`), ``"unknown"`` for a code not in it.
    text : str
        ``smc_status_str(code)``.
    function : str
        The C function that returned it.
    """

    def __init__(self, function: str, code: int, text: str):
        super().__init__(f"{function}: status {code}: {text}")
        self.function, self.code, self.text = function, code, text
        self.name = STATUS_NAMES.get(code, "unknown")


class _Description(ctypes.Structure):
    """``smcN_description`` of ``smcN_describe.h``."""

    _fields_ = [
        ("names", ctypes.POINTER(ctypes.c_char_p)),
        ("values", ctypes.POINTER(ctypes.c_size_t)),
        ("count", ctypes.c_size_t),
    ]


def read_description(dll: ctypes.CDLL, prefix: str) -> list[tuple[list[str], int]]:
    """The entries of the compiled library's ``{prefix}describe()``: (words, number) each
    (:mod:`derive.codegen.describe` says what the words mean)."""
    f = getattr(dll, f"{prefix}describe")
    f.restype, f.argtypes = ctypes.POINTER(_Description), []
    d = f().contents
    out: list[tuple[list[str], int]] = []
    for i in range(int(d.count)):
        name: bytes = d.names[i]
        out.append((name.decode().split(), int(d.values[i])))
    return out


class Types:
    """ctypes Structures of one library (attributes chain, params, ctrl, input, reference,
    sim_state, sim_input, sim_output, ...), built from the library's self-description."""

    # the Structures __init__ sets, one per struct the library describes (the estimator's and the
    # adaptive law's only in a library that has them)
    chain: type[ctypes.Structure]
    params: type[ctypes.Structure]
    ctrl: type[ctypes.Structure]
    input: type[ctypes.Structure]
    reference: type[ctypes.Structure]
    sim_state: type[ctypes.Structure]
    sim_input: type[ctypes.Structure]
    sim_output: type[ctypes.Structure]
    adaptive_params: type[ctypes.Structure]
    adaptive: type[ctypes.Structure]
    estimator_params: type[ctypes.Structure]
    estimator: type[ctypes.Structure]
    # (isinstance(x, types.chain) tests a class made at run time: a value that is not one is cast
    # to PlanarChain where the methods below take either)

    def __init__(self, precision: str, description: Sequence[tuple[Sequence[str], int]], prefix: str) -> None:
        self.precision, self.prefix = precision, prefix
        R: type[ctypes.c_double] | type[ctypes.c_float] = ctypes.c_double if precision == "double" else ctypes.c_float
        self.real = R
        #: (words, number) of every entry of the library's self-description
        self.description = [(list(w), v) for w, v in description]
        one = {w[0]: v for w, v in self.description if len(w) == 1}
        self.n = one["n"]
        self.array = R * self.n
        #: the header's integer macros the description carries, by name without the prefix
        self.macros = {w[1]: v for w, v in self.description if w[0] == "macro"}
        #: smc_law and smc_switching by name, as compiled; the laws and readings built in
        self.laws = {w[1]: v for w, v in self.description if w[0] == "law"}
        self.readings = {w[1]: v for w, v in self.description if w[0] == "reading"}
        self.built_laws = [w[2] for w, _ in self.description if w[:2] == ["built", "law"]]
        self.built_readings = [w[2] for w, _ in self.description if w[:2] == ["built", "reading"]]
        #: {struct: [(field, base type, dims)]}, base type real, int or a struct's name
        self.decl: dict[str, list[tuple[str, str, tuple[int, ...]]]] = {}
        #: sizeof and offsetof of every struct and field as the compiler computed them
        self.compiled: list[int] = []
        for w, v in self.description:
            if w[0] == "struct":
                self.decl[w[1]] = []
                self.compiled.append(v)
            elif w[0] == "field":
                self.decl[w[1]].append((w[2], w[3], tuple(int(d) for d in w[4:])))
                self.compiled.append(v)
        self.by_name: dict[str, type[ctypes.Structure]] = {}
        for sname, fields in self.decl.items():
            cfields: list[tuple[str, Any]] = []
            for fname, base, dims in fields:
                ct: Any
                if base == "real":
                    ct = R
                elif base == "int":
                    ct = ctypes.c_int
                else:
                    ct = self.by_name[base]
                for d in reversed(dims):
                    ct = ct * d
                cfields.append((fname, ct))
            self.by_name[sname] = type(f"{prefix}{sname}", (ctypes.Structure,), {"_fields_": cfields})
            setattr(self, sname, self.by_name[sname])
        self.sizeof_real = one["real"]

    def layout(self) -> list[int]:
        """sizeof and offsetof of every struct and field of the ctypes mirror, in the
        description's order (equal to :attr:`compiled` when the mirror is exact)."""
        out: list[int] = []
        for sname, fields in self.decl.items():
            cls = self.by_name[sname]
            out.append(ctypes.sizeof(cls))
            out.extend(getattr(cls, f[0]).offset for f in fields)
        return out

    def vec(self, values: ArrayLike, size: int | None = None) -> ctypes.Array[Any]:
        """A ctypes real array of ``size`` (default n) values."""
        size = self.n if size is None else size
        arr = np.asarray(values, dtype=float).reshape(-1)
        if arr.shape != (size,):
            raise ValueError(f"expected {size} values, got shape {arr.shape}")
        return (self.real * size)(*arr.tolist())

    def make_chain(self, c: PlanarChain) -> ctypes.Structure:
        """A ``smcN_chain`` holding the chain's numbers (fields of PARAM_LAYOUT)."""
        if c.n != self.n:
            raise ValueError(f"the chain has n = {c.n} links, the library {self.n}")
        ch = self.chain()
        for name, per_joint, *_ in PARAM_LAYOUT:
            if per_joint:
                getattr(ch, name)[:] = list(getattr(c, name))
            else:
                setattr(ch, name, getattr(c, name))
        return ch


def _np(arr: Iterable[float]) -> FloatArray:
    return np.array(list(arr), dtype=float)


def _sources(folder: Path, stem: str) -> list[Path]:
    return [folder / f"{stem}.c", folder / f"{stem}_kernels.c", folder / "smc_runtime.c", folder / f"{stem}_describe.c"]


def _stem_of(folder: Path) -> str:
    kernels = sorted(folder.glob("*_kernels.c"))
    if len(kernels) != 1:
        raise FileNotFoundError(f"{folder}: not a folder written by smcgen generate (expected one *_kernels.c)")
    return kernels[0].name[: -len("_kernels.c")]


def _build(folder: Path, stem: str, precision: str) -> Path:
    """Compile the folder into the cache (once per content, precision, compiler and flags)."""
    cc = os.environ.get("CC") or "cc"
    h = hashlib.sha256()
    h.update(repr((cc, FLAGS, precision, stem)).encode())
    for f in sorted(folder.iterdir()):
        if f.suffix in (".c", ".h") and f.name != "example_main.c":
            h.update(f.name.encode())
            h.update(f.read_bytes())
    key = h.hexdigest()[:24]
    out = cache_dir("lib", f"{stem}-{precision}-{key}")
    so = out / f"lib{stem}.so"
    if so.is_file():
        return so
    out.parent.mkdir(parents=True, exist_ok=True)
    # one compiler per library at a time (parallel test workers, two shells): the second waits
    # and takes the first's result instead of compiling the same sources again
    with exclusive(out.parent / f".{out.name}.lock"):
        if so.is_file():
            return so
        return _compile(folder, stem, precision, out, so, cc)


def _compile(folder: Path, stem: str, precision: str, out: Path, so: Path, cc: str) -> Path:
    """Compile into a temporary folder beside ``out``, then move it to ``out``."""
    tmp = Path(tempfile.mkdtemp(prefix=f".{stem}-", dir=out.parent))
    try:
        argv = [
            cc,
            *FLAGS,
            *(["-DSMC_REAL_FLOAT"] if precision == "float" else []),
            f"-I{folder}",
            *map(str, _sources(folder, stem)),
            "-lm",
            "-o",
            str(tmp / so.name),
        ]
        proc = subprocess.run(argv, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling {folder} failed ({' '.join(argv)}):\n{proc.stderr[-4000:]}")
        try:
            os.replace(tmp, out)
        except OSError:  # another process built it meanwhile
            if not so.is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return so


class Library:
    """A compiled generated library (see :func:`load_library`).

    Attributes
    ----------
    n : int
        Number of links.
    prefix : str
        Symbol prefix (``smc2_``).
    precision : str
        ``double`` or ``float`` (``smc_real``).
    types : Types
        The ctypes Structures of the library's self-description.
    c : ctypes.CDLL
        The raw functions with their prototypes (``c.smc2_step`` ...); ``fn(name)`` gives one
        by its name without the prefix.
    path : pathlib.Path
        The shared library in the cache.
    """

    def __init__(self, folder: str | Path, precision: str = "double") -> None:
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
        folder = Path(folder).resolve()
        stem = _stem_of(folder)
        if not (folder / f"{stem}_describe.c").is_file():
            raise FileNotFoundError(f"{folder}: no {stem}_describe.c (generated by an older smcgen: generate it again)")
        self.prefix, self.precision, self.folder = f"{stem}_", precision, folder
        self.path = _build(folder, stem, precision)
        self.c = dll = ctypes.CDLL(str(self.path), mode=getattr(os, "RTLD_LOCAL", 0))
        # the layout as the library describes itself (smcN_describe), not as a header reads
        self.types = t = Types(precision, read_description(dll, self.prefix), self.prefix)
        self.n = t.n
        P = ctypes.POINTER
        R, RP = t.real, P(t.real)
        protos: dict[str, Sequence[Any]] = {
            "setup": (P(t.ctrl), P(t.params)),
            "step": (P(t.ctrl), P(t.input), R, RP),
            "update": (P(t.ctrl), P(t.params)),
            "reset": (P(t.ctrl),),
            "forward_dynamics": (P(t.chain), RP, RP, RP, RP),
            "inverse_dynamics": (P(t.chain), RP, RP, RP, RP),
            "regressor": (P(t.chain), RP, RP, RP, RP),
            "chain_add_payload": (P(t.chain), R, R, R, R),
            "sim_step": (P(t.params), P(t.chain), P(t.sim_input), R, P(t.sim_state), P(t.sim_output)),
            "params_default": (P(t.params),),
            "plant_default": (P(t.chain),),
        }
        self.has_estimator = "estimator" in t.decl
        if self.has_estimator:
            protos.update(
                {
                    "estimator_params_default": (P(t.estimator_params),),
                    "estimator_setup": (P(t.estimator), P(t.estimator_params)),
                    "estimate": (P(t.estimator), RP, RP, R, P(t.input)),
                    "estimator_reset": (P(t.estimator),),
                }
            )
        if "adaptive" in t.decl:  # the adaptive law's own controller object (docs/laws.md)
            protos.update(
                {
                    "adaptive_setup": (P(t.adaptive), P(t.chain), P(t.adaptive_params)),
                    "adaptive_step": (P(t.adaptive), P(t.input), R, RP),
                    "adaptive_reset": (P(t.adaptive),),
                    "adaptive_set_theta": (P(t.adaptive), RP),
                    "adaptive_params_default": (P(t.adaptive_params),),
                    "regressor2": (P(t.chain), RP, RP, RP, RP, RP),
                }
            )
        for name, args in protos.items():
            f = getattr(dll, self.prefix + name)
            f.restype, f.argtypes = ctypes.c_int, list(args)
        for name, res, args in (
            ("smc_status_str", ctypes.c_char_p, [ctypes.c_int]),
            ("smc_switching_str", ctypes.c_char_p, [ctypes.c_int]),
            ("smc_law_str", ctypes.c_char_p, [ctypes.c_int]),
        ):
            f = getattr(dll, name)
            f.restype, f.argtypes = res, args
        if t.compiled != t.layout() or t.sizeof_real != ctypes.sizeof(R):
            raise RuntimeError(f"{folder}: the ctypes mirror of {stem}_describe.c does not match the compiled layout")
        if t.laws != LAWS or t.readings != READINGS:
            raise RuntimeError(
                f"{folder}: the library's smc_law/smc_switching values {t.laws} {t.readings} are not "
                f"derive/model/laws.py's {LAWS} {READINGS}"
            )

    # -- raw access -----------------------------------------------------------------------
    def fn(self, name: str) -> Any:
        """The raw C function ``{prefix}{name}``."""
        return getattr(self.c, self.prefix + name)

    def c_layout(self) -> list[int]:
        """sizeof/offsetof of every struct field as the C compiler computed them (the library's
        self-description)."""
        return list(self.types.compiled)

    def sizeof_real(self) -> int:
        """``sizeof(smc_real)`` as compiled."""
        return int(self.types.sizeof_real)

    def status_str(self, code: int) -> str:
        """``smc_status_str(code)``."""
        text: bytes = self.c.smc_status_str(int(code))
        return text.decode()

    def check(self, function: str, code: int) -> None:
        """Raise :class:`SmcError` when ``code`` is not SMC_OK."""
        if code != 0:
            raise SmcError(self.prefix + function, int(code), self.status_str(code))

    # -- structures from Python values ------------------------------------------------------
    def chain(self, c: PlanarChain | None = None) -> ctypes.Structure:
        """``smcN_chain`` of ``c`` (the default plant when None)."""
        if c is None:
            ch = self.types.chain()
            self.check("plant_default", self.fn("plant_default")(ch))
            return ch
        return self.types.make_chain(c)

    def params(self, base: ctypes.Structure | None = None, **fields: Any) -> ctypes.Structure:
        """``smcN_params``: ``base`` (a params struct; the library's defaults when None) with
        ``fields`` replaced: ``model=PlanarChain``, ``law``/``switching`` as names
        (``"dsmc"``, ``"step3"``) or ints, arrays for ``kp, kv, w, c, phi, tau_max, z_max``,
        ``freeze_on_saturation`` 0/1."""
        t = self.types
        p = t.params()
        if base is None:
            self.check("params_default", self.fn("params_default")(p))
        else:
            ctypes.memmove(ctypes.addressof(p), ctypes.addressof(base), ctypes.sizeof(p))
        for k, v in fields.items():
            if k == "model":
                p.model = v if isinstance(v, t.chain) else t.make_chain(v)
            elif k == "law":
                p.law = LAWS[v] if isinstance(v, str) else int(v)
            elif k == "switching":
                p.switching = READINGS[v] if isinstance(v, str) else int(v)
            elif k == "freeze_on_saturation":
                p.freeze_on_saturation = int(v)
            elif k in ("kp", "kv", "w", "c", "phi", "tau_max", "z_max"):
                getattr(p, k)[:] = np.broadcast_to(np.asarray(v, dtype=float), (self.n,)).tolist()
            else:
                raise TypeError(f"smcN_params has no field {k!r}")
        return p

    # -- the API with numpy arrays -----------------------------------------------------------
    def _dyn(
        self, name: str, chain: PlanarChain | ctypes.Structure, a: ArrayLike, b: ArrayLike, c: ArrayLike
    ) -> FloatArray:
        t = self.types
        ch = chain if isinstance(chain, t.chain) else t.make_chain(cast(PlanarChain, chain))
        out = t.array()
        self.check(name, self.fn(name)(ch, t.vec(a), t.vec(b), t.vec(c), out))
        return _np(out)

    def inverse_dynamics(
        self, chain: PlanarChain | ctypes.Structure, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike
    ) -> FloatArray:
        """tau = H(q) qdd + M(q, qd) qd + G(q) of ``chain`` (PlanarChain or smcN_chain)."""
        return self._dyn("inverse_dynamics", chain, q, qd, qdd)

    def regressor(
        self, chain: PlanarChain | ctypes.Structure, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike
    ) -> FloatArray:
        """Y (n, NTHETA) of ``smcN_regressor`` (its row-major output, reshaped): tau = Y theta."""
        t = self.types
        ch = chain if isinstance(chain, t.chain) else t.make_chain(cast(PlanarChain, chain))
        nth = t.macros["THETA_PER_JOINT"] * self.n
        out = (t.real * (self.n * nth))()
        self.check("regressor", self.fn("regressor")(ch, t.vec(q), t.vec(qd), t.vec(qdd), out))
        return _np(out).reshape(self.n, nth)

    def chain_add_payload(
        self, chain: PlanarChain | ctypes.Structure, mass: float, x: float, y: float, inertia: float
    ) -> ctypes.Structure:
        """A copy of ``chain`` (PlanarChain or smcN_chain) with a payload merged into its last
        link by ``smcN_chain_add_payload``; SmcError when the C function refuses it."""
        t = self.types
        ch = (
            t.make_chain(cast(PlanarChain, chain))
            if not isinstance(chain, t.chain)
            else t.chain.from_buffer_copy(chain)
        )
        self.check("chain_add_payload", self.fn("chain_add_payload")(ch, mass, x, y, inertia))
        return ch

    def forward_dynamics(
        self, chain: PlanarChain | ctypes.Structure, q: ArrayLike, qd: ArrayLike, tau: ArrayLike
    ) -> FloatArray:
        """qdd = H(q)^-1 (tau - M(q, qd) qd - G(q)); SmcError (SMC_E_NOT_PD) when H is singular."""
        return self._dyn("forward_dynamics", chain, q, qd, tau)

    def controller(self, params: ctypes.Structure | None = None, **fields: Any) -> "Controller":
        """A set-up controller (``smcN_setup``) with ``self.params(params, **fields)``."""
        return Controller(self, self.params(params, **fields))

    def estimator_params(self, base: ctypes.Structure | None = None, **fields: Any) -> ctypes.Structure:
        """``smcN_estimator_params``: ``base`` (the library's defaults when None) with ``fields``
        replaced: ``model=PlanarChain``, ``method`` as a name (``"eso"``, ``"red"``) or int,
        ``use_model`` 0/1/2, ``lead`` (samples), arrays (or one value for every joint) for ``omega, lipschitz, model_q,
        resolution, qd_max``."""
        if not self.has_estimator:
            raise RuntimeError(f"{self.folder}: generated without an estimator (--estimators none)")
        t = self.types
        p = t.estimator_params()
        if base is None:
            self.check("estimator_params_default", self.fn("estimator_params_default")(p))
        else:
            ctypes.memmove(ctypes.addressof(p), ctypes.addressof(base), ctypes.sizeof(p))
        for k, v in fields.items():
            if k == "model":
                p.model = v if isinstance(v, t.chain) else t.make_chain(v)
            elif k == "method":
                p.method = ESTIMATOR_METHODS[v] if isinstance(v, str) else int(v)
            elif k == "use_model":
                p.use_model = int(v)
            elif k == "lead":
                p.lead = float(v)
            elif k in ("omega", "lipschitz", "resolution", "qd_max", "model_q"):
                getattr(p, k)[:] = np.broadcast_to(np.asarray(v, dtype=float), (self.n,)).tolist()
            else:
                raise TypeError(f"smcN_estimator_params has no field {k!r}")
        return p

    def estimator(self, params: ctypes.Structure | None = None, **fields: Any) -> "Estimator":
        """A set-up state estimator (``smcN_estimator_setup``) with
        ``self.estimator_params(params, **fields)``."""
        return Estimator(self, self.estimator_params(params, **fields))

    def sim_step(
        self,
        params: ctypes.Structure | None,
        plant: PlanarChain | ctypes.Structure | None,
        x: ArrayLike,
        refs: Sequence[tuple[ArrayLike, ArrayLike, ArrayLike]],
        ds: ArrayLike,
        dt: float,
    ) -> tuple[FloatArray, dict[str, FloatArray]]:
        """One RK4 step of the closed loop (``smcN_sim_step``).

        Parameters
        ----------
        params : smcN_params or None
            Controller parameters (None: the defaults).
        plant : PlanarChain or smcN_chain or None
            The plant (None: the default plant).
        x : array (3n,)
            ``[q, qd, z]``.
        refs : sequence of 3 (q, qd, qdd)
            Reference at t, t + dt/2, t + dt.
        ds : array (3, n)
            Disturbance torques at those times.

        Returns
        -------
        x_next : ndarray (3n,)
        out : dict
            ``tau``, ``tau_sw``, ``s`` at the step's start.
        """
        t, n = self.types, self.n
        params = self.params() if params is None else params
        pl = (
            self.chain(None)
            if plant is None
            else (plant if isinstance(plant, t.chain) else t.make_chain(cast(PlanarChain, plant)))
        )
        inp = t.sim_input()
        ds = np.asarray(ds, dtype=float).reshape(3, n)
        for k in range(3):
            q, qd, qdd = refs[k]
            inp.ref[k].q[:], inp.ref[k].qd[:], inp.ref[k].qdd[:] = (np.asarray(v, float).tolist() for v in (q, qd, qdd))
            inp.d[k][:] = ds[k].tolist()
        x = np.asarray(x, dtype=float).reshape(3 * n)
        xs = t.sim_state()
        xs.q[:], xs.qd[:], xs.z[:] = x[:n].tolist(), x[n : 2 * n].tolist(), x[2 * n :].tolist()
        out = t.sim_output()
        self.check("sim_step", self.fn("sim_step")(params, pl, inp, dt, xs, out))
        return (
            np.concatenate([_np(xs.q), _np(xs.qd), _np(xs.z)]),
            {"tau": _np(out.tau), "tau_sw": _np(out.tau_sw), "s": _np(out.s)},
        )


class Controller:
    """A ``smcN_ctrl`` owned by Python: set up at construction.

    Attributes ``z``, ``s``, ``tau_sw``, ``tau`` (ndarrays) and ``status`` read the struct, and
    ``tau_unsat`` (the torque before the limit) where the library has the torque limit compiled
    in (None otherwise); ``ctrl`` is the ctypes struct itself.
    """

    def __init__(self, lib: Library, params: ctypes.Structure) -> None:
        self.lib = lib
        self.ctrl = lib.types.ctrl()
        self.setup(params)

    def setup(self, params: ctypes.Structure) -> None:
        """``smcN_setup``: validate, pack, z = 0."""
        self.lib.check("setup", self.lib.fn("setup")(self.ctrl, params))

    def update(self, params: ctypes.Structure | None = None, **fields: Any) -> None:
        """``smcN_update`` (gain scheduling, z kept) with ``lib.params(params, **fields)``."""
        self.lib.check("update", self.lib.fn("update")(self.ctrl, self.lib.params(params, **fields)))

    def reset(self) -> None:
        """``smcN_reset``: z = 0, last outputs 0."""
        self.lib.check("reset", self.lib.fn("reset")(self.ctrl))

    def step(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        qdd: ArrayLike,
        q_ref: ArrayLike,
        qd_ref: ArrayLike,
        qdd_ref: ArrayLike,
        dt: float,
    ) -> FloatArray:
        """One sampled step; returns tau.  On an error SmcError (the state is unchanged)."""
        t = self.lib.types
        inp = t.input()
        for name, v in (("q", q), ("qd", qd), ("qdd", qdd), ("q_ref", q_ref), ("qd_ref", qd_ref), ("qdd_ref", qdd_ref)):
            getattr(inp, name)[:] = np.broadcast_to(np.asarray(v, dtype=float), (t.n,)).tolist()
        tau = t.array()
        self.lib.check("step", self.lib.fn("step")(self.ctrl, inp, dt, tau))
        return _np(tau)

    z = property(lambda self: _np(self.ctrl.z))
    s = property(lambda self: _np(self.ctrl.s))
    tau_sw = property(lambda self: _np(self.ctrl.tau_sw))
    tau = property(lambda self: _np(self.ctrl.tau))
    tau_unsat = property(lambda self: _np(self.ctrl.tau_unsat) if hasattr(self.ctrl, "tau_unsat") else None)
    status = property(lambda self: int(self.ctrl.status))


class Estimator:
    """A ``smcN_estimator`` owned by Python, set up at construction (see :meth:`Library.estimator`).

    ``estimate(q_meas, tau_applied, dt)`` returns ``(q, qd, qdd)``; ``x`` (the state blocks q,
    qd, sigma, sigma' as one array), ``status`` and ``est`` (the ctypes struct) read it.
    """

    def __init__(self, lib: Library, params: ctypes.Structure) -> None:
        self.lib = lib
        self.est = lib.types.estimator()
        self.setup(params)

    def setup(self, params: ctypes.Structure) -> None:
        """``smcN_estimator_setup``: validate, pack, restart."""
        self.lib.check("estimator_setup", self.lib.fn("estimator_setup")(self.est, params))

    def reset(self) -> None:
        """``smcN_estimator_reset``: the next measurement restarts the estimate."""
        self.lib.check("estimator_reset", self.lib.fn("estimator_reset")(self.est))

    def estimate(
        self, q_meas: ArrayLike, tau_applied: ArrayLike, dt: float
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """One sample: ``(q, qd, qdd)`` as arrays; SmcError on an error (the state unchanged)."""
        t = self.lib.types
        inp = t.input()
        self.lib.check("estimate", self.lib.fn("estimate")(self.est, t.vec(q_meas), t.vec(tau_applied), dt, inp))
        return _np(inp.q), _np(inp.qd), _np(inp.qdd)

    x = property(lambda self: _np(self.est.x))
    status = property(lambda self: int(self.est.status))


_LOADED: dict[tuple[str, str, tuple[tuple[str, int, int], ...]], Library] = {}


def load_library(path: str | Path, precision: str = "double") -> Library:
    """Compile (cached) and load the generated library in folder ``path``.

    Parameters
    ----------
    path : str or Path
        A folder written by ``smcgen generate`` (``generated/n3``).
    precision : {"double", "float"}
        ``smc_real`` of the build (``float`` compiles with ``-DSMC_REAL_FLOAT``).

    Returns
    -------
    Library
        ``inverse_dynamics(chain, q, qd, qdd)``, ``forward_dynamics``, ``controller()``
        (setup/step/update/reset), ``sim_step``; errors raise :class:`SmcError`.
    """
    folder = Path(path).resolve()
    key = (
        str(folder),
        precision,
        tuple((f.name, f.stat().st_mtime_ns, f.stat().st_size) for f in sorted(folder.glob("*.[ch]"))),
    )
    lib = _LOADED.get(key)
    if lib is None:
        lib = _LOADED[key] = Library(folder, precision)
    return lib
