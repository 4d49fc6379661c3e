"""The marker lines the decks print into LIGGGHTS's log and screen output, each with its parser.

A deck (``templates/*.lmp.j2``) prints ``print "DEM_STOP ${now}"``: a line that starts with the
marker's name, then its value.  This is the one list of them; the stages, the checkpoint resume
(:mod:`.checkpoint`) and the progress bar (:mod:`.progress`) read the logs through it, and a test
checks that the templates print these markers and no others.
"""
from __future__ import annotations

import re
from dataclasses import dataclass


@dataclass(frozen=True)
class Marker:
    """One marker: its ``name`` as the deck prints it, the regular expression of its ``value``
    and what the value is (``meaning``)."""

    name: str
    value: str
    meaning: str

    def __str__(self) -> str:
        return self.name

    def values(self, log: str) -> list[str]:
        """The values of every line of this marker in ``log``, in order."""
        return re.findall(rf"^{self.name} ({self.value})", log, flags=re.M)

    def steps(self, log: str) -> list[int]:
        """The values as integers (a time step, a round)."""
        return [int(v) for v in self.values(log)]

    def first(self, log: str) -> str | None:
        """The value of the first line of this marker in ``log``, or None."""
        m = re.search(rf"^{self.name} ({self.value})", log, flags=re.M)
        return None if m is None else m.group(1)

    def count(self, log: str) -> int:
        """How many lines of this marker ``log`` holds (a line cut short after the name counts)."""
        return len(re.findall(rf"^{self.name}\b", log, flags=re.M))

    def found(self, log: str) -> bool:
        """Whether ``log`` holds a whole line of this marker."""
        return self.first(log) is not None

    def before(self, log: str) -> str:
        """The text of ``log`` before this marker's first appearance (all of it, if none)."""
        return log.split(self.name)[0]

    def line_end(self, log: str, value) -> int | None:
        """Where the line ``<name> <value>`` ends in ``log`` (after its newline), or None."""
        m = re.search(rf"^{self.name} {re.escape(str(value))}\n", log, flags=re.M)
        return None if m is None else m.end()


STEP = r"\d+"
#: the preparation's pour: a wave inserted (value: the lower edge of its insertion region, m)
DEM_WAVE = Marker("DEM_WAVE", r"\S+", "the lower edge of a pour wave's insertion region, m")
#: a preparation's shaking starts (the first one, then one per top-up)
DEM_VIB_START = Marker("DEM_VIB_START", STEP, "the time step at which a shaking starts")
#: a preparation's top-up round begins
DEM_TOPUP = Marker("DEM_TOPUP", STEP, "the top-up round, from 1")
#: a checkpoint (``checkpoint.<step>.restart``) is complete
DEM_CHECKPOINT = Marker("DEM_CHECKPOINT", STEP, "the time step of the checkpoint written")
#: a preparation has done its part (its restart follows)
DEM_END = Marker("DEM_END", STEP, "the time step at which the preparation ends")
#: a collapse measured h0, at rest before its first cycle
DEM_H0 = Marker("DEM_H0", r"\S+", "h0, the column's height at the start of the vibration, m (full precision)")
#: a collapse has done its part (its record ended, or h/h0 fell below the stop fraction)
DEM_STOP = Marker("DEM_STOP", STEP, "the time step at which the collapse stops")

#: Every marker the decks print, by name.
MARKERS: dict[str, Marker] = {m.name: m for m in (DEM_WAVE, DEM_VIB_START, DEM_TOPUP, DEM_CHECKPOINT, DEM_END,
                                                  DEM_H0, DEM_STOP)}
#: The markers whose value is an integer (a step or a round): those a progress bar follows.
INTEGER_MARKERS = tuple(name for name, m in MARKERS.items() if m.value == STEP)
