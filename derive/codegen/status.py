"""The status codes of the C API: one table (:data:`STATUSES`).

Every other list of them is derived from it: the enum of ``runtime_c/smc_runtime.h`` (its
enumerators with their comments and ``SMC_STATUS_COUNT``) and the message table of
``smc_status_str`` in ``runtime_c/smc_runtime.c`` are rendered from it by
``tools/runtime/enums.py`` (``tests/test_docs.py`` fails when the C and the table drift), and
the Python names of :mod:`derive.codegen.clib` (:data:`STATUS`, :attr:`SmcError.name
<derive.codegen.clib.SmcError>`) are read from it.  A code's value is its position in the table:
``SMC_OK`` (0) first, the errors counting up from 1.

This module knows nothing of sympy or CasADi.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Status", "STATUSES", "STATUS", "STATUS_NAMES"]


@dataclass(frozen=True)
class Status:
    """A status code: ``enum`` its C enumerator, ``doc`` the header's comment on it (empty for
    ``SMC_OK``), ``message`` the text ``smc_status_str`` returns for it."""

    enum: str
    doc: str
    message: str


#: The status codes in the order of their values (0, 1, ...).
STATUSES: tuple[Status, ...] = (
    Status("SMC_OK", "", "ok"),
    Status("SMC_E_NULL", "a required pointer argument is NULL", "a required pointer argument is NULL"),
    Status("SMC_E_DT", "dt is not finite or not > 0", "dt is not finite or not > 0"),
    Status(
        "SMC_E_INPUT",
        "a measured signal or reference is not finite",
        "a measured signal or reference is not finite",
    ),
    Status(
        "SMC_E_PARAM",
        "a parameter is not finite or out of range",
        "a parameter is not finite or out of range",
    ),
    Status(
        "SMC_E_SWITCHING",
        "unknown switching reading, or not compiled in",
        "unknown switching reading, or not compiled in",
    ),
    Status(
        "SMC_E_NOT_PD",
        "the inertia matrix is not positive definite",
        "the inertia matrix is not positive definite",
    ),
    Status(
        "SMC_E_STATE",
        "the state is not finite, or the controller not set up",
        "the controller state is not finite, or the controller was not set up",
    ),
    Status("SMC_E_NONFINITE", "a computed result is not finite (overflow)", "a computed result is not finite"),
    Status("SMC_E_LAW", "unknown control law, or not compiled in", "unknown control law, or not compiled in"),
    Status(
        "SMC_E_SPECIALIZED",
        "params.model is not the model baked in (--specialize)",
        "params.model is not the nominal model baked in at generation (--specialize)",
    ),
    Status(
        "SMC_E_FOLDED",
        "a chain field folded at generation is not its default",
        "a chain field folded at generation does not hold its default (regenerate with --no-fold)",
    ),
    Status(
        "SMC_E_JUMP",
        "an encoder angle moved more in one sample than its speed limit",
        "an encoder angle moved further in one sample than the encoder can at the speed limit",
    ),
)

#: enumerator -> value
STATUS: dict[str, int] = {s.enum: k for k, s in enumerate(STATUSES)}
#: value -> enumerator
STATUS_NAMES: dict[int, str] = {k: s.enum for k, s in enumerate(STATUSES)}
