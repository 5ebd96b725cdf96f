"""The structs of the generated header ``smcN.h``, as plain data: one table that both the header's
template (``templates/smc.h.j2``, ``smc_estimator.h.j2``: the declarations) and the
self-description (:mod:`derive.codegen.describe`: ``smcN_describe.c``'s entries) loop over, so
that the two cannot disagree.

Each struct (:class:`CStruct`) is its name without the symbol prefix and its fields
(:class:`CField`: name, base type, array dimensions, comment).  A field's base type is ``real``
(``smc_real``), ``int`` or another struct's name; each array dimension (:class:`Dim`) is the C
expression the header writes (``SMC2_NQ``, ``4 * SMC2_NQ``) and its value, the number the
self-description's words carry.  The struct's own comment above its ``typedef`` is prose of the
template; the comments of the fields are here, with the fields.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Sequence

from ..model.laws import GAINS

__all__ = ["Dim", "CField", "CStruct", "api_structs"]


@dataclass(frozen=True)
class Dim:
    """One array dimension of a field: ``text`` the C expression, ``value`` its number."""

    text: str
    value: int


@dataclass(frozen=True)
class CField:
    """One field of a struct of ``smcN.h``."""

    #: the C field's name
    name: str
    #: ``real`` (``smc_real``), ``int`` or a struct's name without the prefix (``chain``)
    type: str
    #: the array dimensions, outermost first (none for a scalar)
    dims: tuple[Dim, ...] = ()
    #: its comment's text (without ``/*`` ``*/``); empty: none
    note: str = ""
    #: where the comment goes: after the declaration, on the line above it, or after it when the
    #: line stays within 100 columns and above it otherwise (``fit``)
    place: Literal["after", "above", "fit"] = "after"

    @property
    def dims_text(self) -> str:
        """The declaration's dimensions as C (``[SMC2_NQ]``, ``[3][SMC2_NQ]``, empty)."""
        return "".join(f"[{d.text}]" for d in self.dims)


@dataclass(frozen=True)
class CStruct:
    """A ``typedef struct { ... } {prefix}{name};`` of ``smcN.h``."""

    #: its name without the symbol prefix (``chain``, ``params``, ...)
    name: str
    fields: tuple[CField, ...]


def api_structs(
    n: int,
    PU: str,
    chain: Sequence[tuple[str, bool, str]],
    protections: Sequence[str],
    npk: int,
    ndk: int,
    np_: int,
    ntheta_base: int,
    estimator: bool,
) -> list[CStruct]:
    """Every struct of the header of an ``n``-link library with macro prefix ``PU``, in the
    header's order (the self-description's).

    Parameters
    ----------
    chain : sequence of (name, per_joint, comment)
        ``smcN_chain``'s fields (:func:`~derive.codegen.plan.chain_field_rows`).
    protections : sequence of str
        The protections compiled in (``tau_max`` adds ``smcN_ctrl.tau_unsat``).
    npk, ndk, np_, ntheta_base : int
        The values of ``{PU}NPK``, ``{PU}NDK``, ``{PU}NP`` and ``{PU}NTHETA_BASE``.
    estimator : bool
        An estimator is compiled in (the structs ``estimator_params``, ``estimator``).
    """
    nq = (Dim(f"{PU}NQ", n),)

    def real(name: str, note: str = "", place: Literal["after", "above", "fit"] = "after") -> CField:
        return CField(name, "real", nq, note, place)

    def arr(name: str, dim: Dim, note: str = "", place: Literal["after", "above", "fit"] = "after") -> CField:
        return CField(name, "real", (dim,), note, place)

    def integer(name: str, note: str = "", place: Literal["after", "above", "fit"] = "after") -> CField:
        return CField(name, "int", (), note, place)

    out = [
        CStruct("chain", tuple(CField(nm, "real", nq if pj else (), note, "fit") for nm, pj, note in chain)),
        CStruct(
            "params",
            (
                CField("model", "chain", (), "nominal model H0, M0, G0"),
                integer("law", "smc_law: SMC_LAW_DSMC (default), SMC_LAW_SMC_SGN, ..."),
                integer("switching", "smc_switching, for SMC_LAW_DSMC"),
                *(real(g.name, g.doc) for g in GAINS),
                integer("freeze_on_saturation", "1: hold z while any joint's torque saturates"),
            ),
        ),
        CStruct(
            "ctrl",
            (
                arr("pk", Dim(f"{PU}NPK", npk), "packed parameters in the kernels' layout (private)"),
                arr(
                    "dk",
                    Dim(f"{PU}NDK", ndk),
                    "what the step kernel computes from them alone, set by setup/update (private)",
                    "above",
                ),
                integer("kernel", "1 + the selected step kernel; 0: not set up (private)"),
                integer("law", "params.law at setup"),
                integer("switching", "params.switching at setup"),
                real("z", "switching state (layout depends on the reading)"),
                real("s", "S of the last successful step"),
                real("tau_sw", "tau_sw of the last successful step [N m]"),
                *(
                    (real("tau_unsat", "the last good step's tau before the limit tau_max [N m]"),)
                    if "tau_max" in protections
                    else ()
                ),
                real("tau", "tau of the last successful step [N m]"),
                integer("status", "status of the last call"),
            ),
        ),
        CStruct(
            "input",
            (
                real("q", "measured joint angles [rad]"),
                real("qd", "measured joint rates [rad/s]"),
                real("qdd", "measured (or filtered) joint accelerations [rad/s^2]"),
                real("q_ref", "reference q_d [rad]"),
                real("qd_ref", "reference q_d' [rad/s]"),
                real("qdd_ref", "reference q_d'' [rad/s^2]"),
            ),
        ),
        CStruct("reference", (real("q"), real("qd"), real("qdd"))),
        CStruct("sim_state", (real("q"), real("qd"), real("z"))),
        CStruct(
            "sim_input",
            (
                CField("ref", "reference", (Dim("3", 3),)),
                CField("d", "real", (Dim("3", 3), *nq), "disturbance added to the plant's torque [N m]"),
            ),
        ),
        CStruct(
            "sim_output",
            (real("tau", "tau_eq + tau_sw (saturated), disturbance excluded"), real("tau_sw"), real("s")),
        ),
    ]
    nb = Dim(f"{PU}NTHETA_BASE", ntheta_base)
    out += [
        CStruct(
            "adaptive_params",
            (
                real("c", "surface slope [1/s], > 0"),
                real("k", "gain of -k s [N m s/rad], > 0"),
                real("ks", "robust term -ks sat(s / phi) [N m], >= 0"),
                real("phi", "its boundary layer [rad/s], > 0"),
                real("tau_max", "torque limit [N m], >= 0; 0 = no limit"),
                arr("gamma", nb, "adaptation gain (diagonal), > 0"),
                arr("lo", nb, "projection box: lo < hi, lo > 0 on the J"),
                arr("hi", nb),
                arr("theta0", nb, "initial estimate (smcN_adaptive_reset), in [lo, hi]"),
            ),
        ),
        CStruct(
            "adaptive",
            (
                arr("p", Dim(f"{PU}NP", np_), "the nominal chain packed (private)"),
                CField("ap", "adaptive_params", (), "the parameters of the setup (private)"),
                integer("ready", "1 after a successful setup (private)"),
                arr("theta", nb, "the estimate: read freely; write with smcN_adaptive_set_theta", "above"),
                real("s", "s of the last successful step"),
                real("tau", "tau of the last successful step [N m] (the safe torque)"),
                integer("status", "status of the last call"),
            ),
        ),
    ]
    if estimator:
        nq4 = Dim(f"4 * {PU}NQ", 4 * n)
        out += [
            CStruct(
                "estimator_params",
                (
                    CField("model", "chain", (), "nominal model of f0"),
                    integer("method", "smc_estimator_method"),
                    integer(
                        "use_model",
                        "2: f0 = B0 tau, B0 = H0(model_q)^-1 fixed; 1: the forward dynamics; 0: none",
                        "above",
                    ),
                    CField(
                        "lead", "real", (), "eso: qdd = f0 + sigma + lead dt sigma' [samples], finite, >= 0", "above"
                    ),
                    real("omega", "eso: observer bandwidth [rad/s], > 0 for eso"),
                    real("lipschitz", "red: bound L on |sigma'| [rad/s^3], > 0 for red"),
                    real("resolution", "one encoder count [rad] (2 pi / counts per rev), >= 0"),
                    real("qd_max", "speed limit of the jump check [rad/s], >= 0; 0 = no check"),
                    real("model_q", "use_model 2: the angles of B0 [rad], finite"),
                ),
            ),
            CStruct(
                "estimator",
                (
                    arr("pk", Dim(f"{PU}NEPK", np_ + n + 2), "packed parameters (private)"),
                    arr("x", nq4, "state blocks q, qd, sigma, sigma' (private)"),
                    arr("kg", nq4, "the method's gains for the sample time kg_dt (private)"),
                    CField("kg_dt", "real", (), "the dt of kg; 0: none yet (private)"),
                    arr(
                        "b0",
                        Dim(f"{PU}NQ * {PU}NQ", n * n),
                        "use_model 2: H0(model_q)^-1, column-major; else 0 (private)",
                        "above",
                    ),
                    real("y_last", "last accepted measurement [rad]"),
                    real("resolution", "params.resolution"),
                    real("qd_max", "params.qd_max"),
                    real("q", "estimates of the last successful call"),
                    real("qd"),
                    real("qdd"),
                    integer("kernel", "1 + the method's kernel; 0: not set up (private)"),
                    integer("full", "1: the forward-dynamics kernel (use_model 1); 0: the b0 one (private)", "above"),
                    integer("started", "0 until the first measurement after setup/reset"),
                    integer("status", "status of the last call"),
                ),
            ),
        ]
    return out
