"""The control laws, the switching readings, the gains and the state estimators: one table each.

Every other list of them is derived from these tables: the names the robot-file reader and the
CLI accept (:data:`CONTROL_LAWS`, :data:`SWITCHING_READINGS`, :data:`ROBOT_LAWS`), the C
enumerators the generator writes (:data:`LAW_ENUM`, :data:`READING_ENUM`), the gain fields of
``smcN_params`` with their validation rules (:data:`GAINS`: the header's declarations, the
check table of ``smcN.c``, the kernels' inputs) and the Python mirror of the compiled library
(``derive.codegen.clib.LAWS``, ``READINGS``).  The C enums ``smc_law`` and ``smc_switching``
live in the shared runtime (``runtime_c/smc_runtime.h``, one header for every generated
library), rendered from these tables by ``tools/runtime/enums.py`` with ``smc_law_str``,
``smc_switching_str`` and the enum ``smc_estimator_method`` of :data:`ESTIMATORS`
(tests/test_docs.py fails when the C and the tables drift); a library's self-description
(``smcN_describe``) reports the values it was compiled with, and ``load_library`` refuses a
library whose values differ from these tables.

This module knows nothing of sympy or CasADi.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "Choice",
    "Gain",
    "LAWS",
    "READINGS",
    "GAINS",
    "ESTIMATORS",
    "ESTIMATOR_NAMES",
    "ESTIMATOR_ENUM",
    "CONTROL_LAWS",
    "SWITCHING_READINGS",
    "ROBOT_LAWS",
    "GAIN_NAMES",
    "LAW_ENUM",
    "READING_ENUM",
    "LAW_VALUES",
    "READING_VALUES",
]


@dataclass(frozen=True)
class Choice:
    """One value of a C enum of the runtime (a law of ``smcN_step``, a reading of the dynamic
    sliding mode's switching term, a state estimator of ``smcN_estimate``): ``name`` as the CLI
    and robot files spell it, ``enum`` its enumerator (its value: the position in its table,
    :data:`LAWS`, :data:`READINGS` or :data:`ESTIMATORS`), ``summary`` in words."""

    name: str
    enum: str
    summary: str


@dataclass(frozen=True)
class Gain:
    """A gain or limit of ``smcN_params`` (an ``smc_real`` array of NQ): ``name`` (the C field,
    the kernels' input), ``rule`` a valid value obeys (a key of
    :data:`~derive.model.chain.PARAM_RULES`), ``doc`` (the header's comment)."""

    name: str
    rule: str
    doc: str


#: The control laws smcgen can build, in the order of ``smc_law`` (0, 1, ...).
LAWS: tuple[Choice, ...] = (
    Choice("dsmc", "SMC_LAW_DSMC", "dynamic sliding mode (paper eqs. 13-15); reading in params.switching"),
    Choice("smc-sgn", "SMC_LAW_SMC_SGN", "conventional sliding mode (eqs. 5-6), S = e' + c e, sgn(S)"),
    Choice("smc-sat", "SMC_LAW_SMC_SAT", "the same with a boundary layer sat(S / phi)"),
    Choice("smc-tanh", "SMC_LAW_SMC_TANH", "the same with tanh(S / phi)"),
    Choice("ct", "SMC_LAW_CT", "computed torque alone (tau_sw = 0)"),
    Choice("sta", "SMC_LAW_STA", "super-twisting on S = e' + c e: k1 in kv, k2 in w, k3 in kp"),
)

#: The three readings of the switching term, default first, in the order of ``smc_switching``.
READINGS: tuple[Choice, ...] = (
    Choice("lyapunov", "SMC_SWITCHING_LYAPUNOV", "tau_sw = -H0(q) z, z' = sgn(S) W"),
    Choice("paper-literal", "SMC_SWITCHING_PAPER_LITERAL", "tau_sw = -z, z' = sgn(S) (H0(q) W)"),
    Choice("step3", "SMC_SWITCHING_STEP3", "tau_sw = -z, z' = H0(q) (sgn(S) W)"),
)

#: The gains and limits of ``smcN_params``, in their struct order (consecutive arrays of NQ).
GAINS: tuple[Gain, ...] = (
    Gain("kp", "finite", "Kp diagonal [1/s^2] of S = e'' + Kv e' + Kp e, finite"),
    Gain("kv", "finite", "Kv diagonal [1/s], finite"),
    Gain("w", "nonneg", "switching weight W, >= 0 ([rad/s^3] dsmc, [rad/s^2] smc)"),
    Gain("c", "finite", "slope of S = e' + c e [1/s] (conventional laws), finite"),
    Gain("phi", "nonneg", "boundary-layer width of sat/tanh(S/phi), > 0 for those laws"),
    Gain("tau_max", "nonneg", "torque limit per joint [N m], >= 0; 0 = no limit"),
    Gain("z_max", "nonneg", "anti-windup bound on |z_i|, >= 0; 0 = no bound"),
)

#: The state estimators of the C API, in the order of ``smc_estimator_method`` (0, 1, ...).
ESTIMATORS: tuple[Choice, ...] = (
    Choice("eso", "SMC_ESTIMATOR_ESO", "extended-state observer on the nominal model, exact discrete poles"),
    Choice("red", "SMC_ESTIMATOR_RED", "Levant's robust exact differentiator (order 2) on the nominal model"),
)

#: The control laws by name: ``dsmc`` the paper's dynamic sliding mode (eqs. 13-15); ``smc-sgn``
#: the conventional sliding mode (eqs. 5-6, S = e' + c e) with sgn; ``smc-sat`` and ``smc-tanh``
#: the same with a boundary layer sat(S/phi) or tanh(S/phi); ``ct`` computed torque alone
#: (W = 0); ``sta`` the super-twisting algorithm on S = e' + c e (docs/laws.md).
CONTROL_LAWS: tuple[str, ...] = tuple(law.name for law in LAWS)
#: The readings of the switching term by name (see docs/conventions.md), default first.
SWITCHING_READINGS: tuple[str, ...] = tuple(r.name for r in READINGS)
#: The laws a robot file's ``law`` may name: those of :data:`CONTROL_LAWS` (the laws of
#: ``smcN_step``) and ``adaptive``, the Slotine-Li law of its own object ``smcN_adaptive_*``
#: (every generated library has it; ``simulate``, ``montecarlo``, ``sampled`` run it).
ROBOT_LAWS: tuple[str, ...] = CONTROL_LAWS + ("adaptive",)
#: The gain fields by name, in struct order (the kernels' gain inputs).
GAIN_NAMES: tuple[str, ...] = tuple(g.name for g in GAINS)
#: name -> C enumerator
LAW_ENUM: dict[str, str] = {law.name: law.enum for law in LAWS}
READING_ENUM: dict[str, str] = {r.name: r.enum for r in READINGS}
#: name -> the enumerator's value
LAW_VALUES: dict[str, int] = {law.name: k for k, law in enumerate(LAWS)}
READING_VALUES: dict[str, int] = {r.name: k for k, r in enumerate(READINGS)}
#: the estimators by name, in enum order; name -> C enumerator
ESTIMATOR_NAMES: tuple[str, ...] = tuple(e.name for e in ESTIMATORS)
ESTIMATOR_ENUM: dict[str, str] = {e.name: e.enum for e in ESTIMATORS}
