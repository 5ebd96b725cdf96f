"""smcgen's Python package: robot description, symbolic dynamics, code generation.

Public entry points::

    from derive import PlanarChain, derive_dynamics
    from derive import load_library     # a generated C library in Python (ctypes, numpy)
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# The entry points are imported on first use (PEP 562), so that `import derive` -- and every
# `smcgen` command that stops at bad input or needs no symbolic model -- does not pay for
# sympy and CasADi.
_LAZY = {
    "ControllerSpec": ".model.spec",
    "PlanarChain": ".model.chain",
    "RobotError": ".model.validate",
    "RobotSpec": ".model.spec",
    "load_robot": ".model.robotfile",
    "DynamicsModel": ".model.dynamics",
    "derive_dynamics": ".model.dynamics",
    "SmcError": ".codegen.clib",
    "load_library": ".codegen.clib",
}

if TYPE_CHECKING:
    from .codegen.clib import SmcError, load_library
    from .model.chain import PlanarChain
    from .model.dynamics import DynamicsModel, derive_dynamics
    from .model.robotfile import load_robot
    from .model.spec import ControllerSpec, RobotSpec
    from .model.validate import RobotError


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "ControllerSpec",
    "DynamicsModel",
    "PlanarChain",
    "RobotError",
    "RobotSpec",
    "SmcError",
    "derive_dynamics",
    "load_library",
    "load_robot",
    "__version__",
]
