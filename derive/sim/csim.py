"""The C engine: run the closed loop with the compiled generated library.

The library for n links is generated (the same :mod:`derive.codegen` path as
``make generate``) into ``build/engine/n{N}-{hash}/`` and compiled together with the
simulation program ``runtime_c/smc_sim.c``; the program is run with the parameters on its
command line and its rows are read back (binary doubles, ``--format f64``: :func:`read_rows`) as a
:class:`~derive.sim.reference.SimResult`.  Builds are
cached by the generator's input hash, so a second run costs only the simulation.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Sequence

import numpy as np

from ..atomic import exclusive
from ..codegen.config import GenerateConfig, default_robot, input_hash
from ..codegen.render import generate
from ..model.chain import PlanarChain
from ..model.joint_terms import FRICTION_COMPENSATION
from ..resources import RUNTIME, cache_dir
from .reference import Case, SimResult

__all__ = [
    "build_sim_program",
    "sim_program_path",
    "simulate_c",
    "CEngineError",
    "engine_folder",
    "adaptive_gains",
    "engine_adaptive",
    "ENGINE_ADAPTIVE_FLAGS",
]

BUILD = cache_dir("engine")
CFLAGS = [
    "-std=c99",
    "-O2",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-Wshadow",
    "-Wdouble-promotion",
    "-Wfloat-conversion",
]


#: (gravity, lateral) of the engines' adaptive base set: J, then beta_1 .. beta_n (beta_1's
#: column of the regressor is zero for a chain without gravity, so the set holds every chain
#: with lcy = 0; :func:`engine_adaptive`)
ENGINE_ADAPTIVE_FLAGS = (True, False)


class CEngineError(RuntimeError):
    """The C simulation could not be built or reported an error."""


def build_sim_program(
    n: int,
    precision: str = "double",
    cc: str | None = None,
    extra_flags: Sequence[str] = (),
    tag: str = "",
    friction: str = FRICTION_COMPENSATION,
) -> Path:
    """Generate the n-link library and compile the simulation program; returns its path.

    Parameters
    ----------
    n : int
    precision : {"double", "float"}
    cc : str, optional
        C compiler (default: ``$CC`` or ``cc``).
    extra_flags : sequence of str
        More compiler flags (e.g. sanitizers); ``tag`` names that variant in the cache.
    friction : {"reference", "measured"}
        The velocity the controller's friction compensation is compiled to use.
    """
    config, exe, cc = _program(n, precision, cc, extra_flags, tag, friction)
    sim_src = RUNTIME / "smc_sim.c"
    base = exe.parent
    if exe.exists():
        return exe
    base.mkdir(parents=True, exist_ok=True)
    with exclusive(base / ".lock"):  # one builder at a time (parallel tests, two shells)
        if exe.exists():
            return exe
        return _compile(config, base, exe, cc, precision, extra_flags, sim_src, n)


def sim_program_path(
    n: int,
    precision: str = "double",
    cc: str | None = None,
    extra_flags: Sequence[str] = (),
    tag: str = "",
    friction: str = FRICTION_COMPENSATION,
) -> Path:
    """Where :func:`build_sim_program` puts (or finds) the program, without building it.

    The file name holds a hash of the generator's inputs, the simulation program's source,
    the compiler and the flags, so two machines with the same smcgen and compiler agree on it
    (a cluster worker checks its own build against the client's name).
    """
    return _program(n, precision, cc, extra_flags, tag, friction)[1]


def _engine_config(n: int, friction: str = FRICTION_COMPENSATION) -> GenerateConfig:
    """The engines' library: every chain term a runtime input (the engines run any chain, general
    links included), the friction compensation ``friction`` compiled in."""
    robot = default_robot(n)
    if friction != robot.controller.friction_compensation:
        robot = dataclasses.replace(
            robot, controller=dataclasses.replace(robot.controller, friction_compensation=friction)
        )
    return GenerateConfig(n=n, robot=robot, fold=False, adaptive_flags=ENGINE_ADAPTIVE_FLAGS)


def _program(
    n: int, precision: str, cc: str | None, extra_flags: Sequence[str], tag: str, friction: str = FRICTION_COMPENSATION
):
    if precision not in ("double", "float"):
        raise ValueError(f"precision must be double or float, got {precision!r}")
    cc = cc or os.environ.get("CC", "cc")
    config = _engine_config(n, friction)
    digest = input_hash(config)[:16]
    sim_text = (RUNTIME / "smc_sim.c").read_text() + (RUNTIME / "smc_n.h").read_text()
    key = hashlib.sha256((digest + precision + cc + " ".join(extra_flags) + sim_text).encode())
    return config, BUILD / f"n{n}-{digest}" / f"smc_sim_{precision}{tag}-{key.hexdigest()[:8]}", cc


def engine_folder(n: int, friction: str = FRICTION_COMPENSATION) -> Path:
    """The generated folder ``n{N}/`` of the engines' library (:func:`_engine_config`),
    generated once into the same cache as :func:`build_sim_program`'s builds."""
    config = _engine_config(n, friction)
    base = BUILD / f"n{n}-{input_hash(config)[:16]}"
    gen = base / f"n{n}"
    if (gen / f"smc{n}.h").exists():
        return gen
    base.mkdir(parents=True, exist_ok=True)
    with exclusive(base / ".lock"):
        if not (gen / f"smc{n}.h").exists():
            generate(config, base)
    return gen


def _compile(config, base: Path, exe: Path, cc: str, precision: str, extra_flags, sim_src: Path, n: int) -> Path:
    gen = base / f"n{n}"
    if not (gen / f"smc{n}.h").exists():
        generate(config, base)
    srcs = [sim_src, gen / f"smc{n}.c", gen / f"smc{n}_kernels.c", gen / "smc_runtime.c"]
    flags = CFLAGS + (["-DSMC_REAL_FLOAT"] if precision == "float" else []) + list(extra_flags)
    fd, tmp = tempfile.mkstemp(prefix=".smc_sim-", dir=base)
    os.close(fd)
    cmd = [cc, *flags, f"-DSMC_N={n}", f"-I{gen}", *map(str, srcs), "-lm", "-o", tmp]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        os.unlink(tmp)
        raise CEngineError(f"compiling the simulation program failed: {proc.stderr.strip()[:2000]}")
    os.replace(tmp, exe)
    return exe


def _csv(xs) -> str:
    return ",".join(repr(float(x)) for x in xs)


def sim_command(
    exe: Path,
    nominal: PlanarChain,
    actual: PlanarChain,
    alpha,
    W,
    switching: str,
    dt: float,
    T: float,
    t0: float,
    case: Case,
    q0,
    qd0,
    out: Path,
    law: str = "dsmc",
    c=None,
    phi=None,
    tau_max=None,
    z_max=None,
    freeze: bool = False,
    k1=None,
    k3=None,
    adaptive: dict | None = None,
) -> list:
    """The command line of the simulation program for one run (``law="sta"``: k3 in --kp, k1 in
    --kv, the fields of smcN_params that carry them; ``law="adaptive"``: the gains of
    ``adaptive``, a dict as :func:`~derive.codegen.laws_adaptive.adaptive_defaults` returns,
    its c, phi and tau_max unless ``c``, ``phi``, ``tau_max`` are given)."""
    alpha = np.asarray(alpha, float)
    n = len(alpha)
    W = np.zeros(n) if W is None else W
    if law == "adaptive":
        if adaptive is None:
            raise ValueError("law 'adaptive' needs its gains (adaptive=adaptive_defaults(robot))")
        adaptive = engine_adaptive(nominal, adaptive)
        c = adaptive["c"] if c is None else c
        phi = adaptive["phi"] if phi is None else phi
        if tau_max is None and any(float(v) > 0 for v in adaptive["tau_max"]):
            tau_max = adaptive["tau_max"]
    kp, kv = alpha * alpha, 2.0 * alpha
    if law == "sta":
        kp = np.zeros(n) if k3 is None else np.asarray(k3, float)
        kv = 1.5 * np.sqrt(np.asarray(W, float) / 1.1) if k1 is None else np.asarray(k1, float)
    cmd = [
        str(exe),
        "--nominal",
        _csv(nominal.as_vector()),
        "--actual",
        _csv(actual.as_vector()),
        "--kp",
        _csv(kp),
        "--kv",
        _csv(kv),
        "--w",
        _csv(W),
        "--switching",
        switching,
        "--dt",
        repr(float(dt)),
        "--T",
        repr(float(T)),
        "--t0",
        repr(float(t0)),
        "--q0",
        _csv(q0),
        "--qd0",
        _csv(qd0),
        "--ref-c",
        _csv(case.c),
        "--ref-a",
        _csv(case.a),
        "--ref-omega",
        repr(case.omega),
        "--dist",
        _csv(case.D),
        "--dist-omega",
        repr(case.omega_d),
        "--out",
        str(out),
        "--law",
        law,
        "--c",
        _csv(alpha if c is None else c),
        "--phi",
        _csv([0.05] * n if phi is None else phi),
        "--freeze",
        "1" if freeze else "0",
    ]
    if math.isfinite(case.t_step) and any(case.step):
        cmd += ["--dist-step", _csv(case.step), "--t-step", repr(case.t_step)]
    if tau_max is not None:
        cmd += ["--tau-max", _csv(tau_max)]
    if z_max is not None:
        cmd += ["--z-max", _csv(z_max)]
    if law == "adaptive":
        for opt, key in (("--k", "k"), ("--ks", "ks"), ("--gamma", "gamma")):
            cmd += [opt, _csv(adaptive[key])]
        cmd += ["--theta-lo", _csv(adaptive["lo"]), "--theta-hi", _csv(adaptive["hi"])]
        cmd += ["--theta0", _csv(adaptive["theta0"])]
    return cmd


def adaptive_gains(robot) -> dict | None:
    """The adaptive law's gains of a robot file whose ``law`` is ``adaptive``
    (:func:`~derive.codegen.laws_adaptive.adaptive_defaults`), else None.

    Raises
    ------
    ValueError
        When the robot file's adaptive gains do not fit its nominal chain.
    """
    if robot.controller.law != "adaptive":
        return None
    from ..codegen.laws_adaptive import adaptive_defaults

    return adaptive_defaults(robot)


def engine_adaptive(nominal: PlanarChain, adaptive: dict) -> dict:
    """The adaptive gains ``adaptive`` (in the nominal chain's base set) in the engines' set
    (:data:`ENGINE_ADAPTIVE_FLAGS`): a chain without gravity has no beta_1, whose column is then
    zero; it is added with theta0 = 0 in [-1, 1] and gamma 1, so that it stays 0.

    Raises
    ------
    ValueError
        For a nominal chain with lateral offsets (lcy != 0), whose gamma columns the engines'
        library does not have, in one line.
    """
    from ..codegen.laws_adaptive import base_count, base_flags

    gravity, lateral = base_flags(nominal)
    if lateral:
        raise ValueError(
            "the C engine's adaptive law has no gamma (lcy) parameters: a nominal chain with lcy != 0 "
            "runs on --engine python"
        )
    n = nominal.n
    if gravity or len(adaptive.get("gamma", ())) == base_count(n, *ENGINE_ADAPTIVE_FLAGS):
        return adaptive  # already the engines' set
    out = dict(adaptive)
    for key, v in (("gamma", 1.0), ("lo", -1.0), ("hi", 1.0), ("theta0", 0.0)):
        out[key] = list(adaptive[key][:n]) + [v] + list(adaptive[key][n:])
    return out


def read_rows(path: Path, n: int) -> SimResult:
    """The rows the simulation program wrote with ``--format f64`` (t, q, q', tau, tau_sw, S:
    1 + 5n doubles a row, the machine's byte order): the numbers of its CSV, bit for bit,
    without printing and parsing them as text (a 10 s run at dt = 1e-4 is a million numbers).

    Raises
    ------
    CEngineError
        When the file's size is not a whole number of rows.
    """
    data = np.fromfile(path, dtype=np.float64)
    width = 1 + 5 * n
    if data.size % width:
        raise CEngineError(f"{path}: {data.size} numbers are not rows of {width}")
    return SimResult.from_rows(data.reshape(-1, width), n)


def simulate_c(
    nominal: PlanarChain,
    actual: PlanarChain,
    alpha,
    W,
    switching: str = "lyapunov",
    dt: float = 1e-3,
    T: float = 10.0,
    t0: float = 0.0,
    case: Case | None = None,
    q0=None,
    qd0=None,
    law: str = "dsmc",
    c=None,
    phi=None,
    tau_max=None,
    z_max=None,
    freeze: bool = False,
    precision: str = "double",
    exe: Path | None = None,
    k1=None,
    k3=None,
    friction: str = FRICTION_COMPENSATION,
    adaptive: dict | None = None,
) -> SimResult:
    """Closed loop with the compiled generated C library (same arguments as
    :func:`derive.sim.reference.simulate`, plus ``precision`` and a prebuilt ``exe``; ``friction``
    chooses the library built, when ``exe`` is not given).  ``law="adaptive"`` runs the
    Slotine-Li law with the gains ``adaptive`` (:func:`sim_command`), RK4 on [q, q', theta] as
    :func:`derive.sim.adaptive.simulate_adaptive` (``alpha`` and ``W`` are then not used).

    Raises
    ------
    CEngineError
        When the build fails or the library reports an error status.
    """
    n = nominal.n
    if actual.n != n:
        raise ValueError(f"nominal has n = {n} links but actual has n = {actual.n}")
    case = case or Case.paper(n)
    if law == "adaptive":
        if adaptive is None:
            raise ValueError("law 'adaptive' needs its gains (adaptive=adaptive_defaults(robot))")
        adaptive = engine_adaptive(nominal, adaptive)
    q0 = np.zeros(n) if q0 is None else np.asarray(q0, float)
    qd0 = np.zeros(n) if qd0 is None else np.asarray(qd0, float)
    exe = exe or build_sim_program(n, precision, friction=friction)
    with tempfile.TemporaryDirectory(prefix="smcgen-sim-") as tmp:
        out = Path(tmp) / "sim.f64"
        cmd = sim_command(
            exe,
            nominal,
            actual,
            alpha,
            W,
            switching,
            dt,
            T,
            t0,
            case,
            q0,
            qd0,
            out,
            law=law,
            c=c,
            phi=phi,
            tau_max=tau_max,
            z_max=z_max,
            freeze=freeze,
            k1=k1,
            k3=k3,
            adaptive=adaptive,
        )
        proc = subprocess.run([*cmd, "--format", "f64"], capture_output=True, text=True)
        if proc.returncode != 0:
            raise CEngineError(
                proc.stderr.strip().splitlines()[-1]
                if proc.stderr.strip()
                else f"simulation program exited with {proc.returncode}"
            )
        res = read_rows(out, n)
    res.meta = {
        "engine": "c",
        "precision": precision,
        "law": law,
        "switching": switching,
        "dt": dt,
        "T": T,
        "t0": t0,
        "alpha": list(map(float, alpha)),
        "W": None if W is None else list(map(float, W)),
        "friction": friction,
    }
    return res


def clean_cache() -> None:
    """Remove every cached build."""
    shutil.rmtree(BUILD, ignore_errors=True)
