"""The printed report of one ``smcgen`` command: a result object that renders itself.

The commands' functions (``derive.studies.simulation``, ``design_run``, ``identify_run``,
``runs``) return a :class:`Report` (or a subclass holding more): the lines the command prints,
in order, which :meth:`Report.render` joins and ``derive.cli`` writes to stdout.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Report"]


@dataclass
class Report:
    """What a command prints.

    Attributes
    ----------
    lines : list of str
        One printed line each, without the newline.
    """

    lines: list[str] = field(default_factory=list)

    def render(self) -> str:
        """The report as printed (each line ending in a newline)."""
        return "".join(line + "\n" for line in self.lines)
