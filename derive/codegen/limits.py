"""The generator's limits, in a module of their own so that the command line can name them
without importing the symbolic and CasADi stages."""

from __future__ import annotations

__all__ = ["MAX_N"]

#: the largest n that ``smcgen generate`` emits (the generated C stays small and fast up to it)
MAX_N = 30
