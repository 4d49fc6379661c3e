"""Progress of a LIGGGHTS run, read from its step output.

LIGGGHTS prints a thermo line every period (``thermo`` in the decks): a header
that starts with ``Step``, then rows whose first number is the time step, up to
the ``Loop time`` line that ends each ``run``.  The decks also print markers,
``DEM_VIB_START <step>``, ``DEM_TOPUP <round>``, ``DEM_STOP <step>``, ... (:mod:`.markers`).  A
:class:`StepPlan` says which steps a run goes through (from the deck, before it
runs: the start, the expected end, and how the markers refine that end when
the deck loops); :class:`ThermoParser` reads the steps and markers from the
output as it grows; :class:`RunProgress` shows them as a tqdm bar with an ETA.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Callable

from .markers import INTEGER_MARKERS

#: a marker line whose value is an integer (a step or a round)
_MARKER = re.compile(rf"^({'|'.join(INTEGER_MARKERS)})\s+(-?\d+)\s*$")


@dataclass
class StepPlan:
    """The steps of a run: from ``start`` (a restart's step, else 0) to ``end`` (the expected
    last step; an estimate when the deck loops).  ``markers``: {marker: f(value, count, step)}
    returning the new ``end`` when the deck prints ``marker value`` for the ``count``-th time at
    time step ``step``.  ``dt``: s per step (the bar shows the simulated time too)."""

    start: int = 0
    end: int = 0
    dt: float = 0.0
    markers: dict[str, Callable[[int, int, int], int]] = field(default_factory=dict)


class ThermoParser:
    """Time steps and markers from LIGGGHTS's screen output, fed in chunks as it is written
    (a chunk may end in the middle of a line)."""

    def __init__(self):
        self._partial = ""
        self._thermo = False  # between a ``Step ...`` header and its ``Loop time`` line

    def feed(self, text: str) -> list[tuple[str, int]]:
        """Events in ``text``: ("step", step) for each thermo row, (marker, value) for each
        marker line, in order."""
        lines = (self._partial + text).split("\n")
        self._partial = lines.pop()
        events = []
        for line in lines:
            event = self._line(line.strip())
            if event is not None:
                events.append(event)
        return events

    def _line(self, line: str):
        if not line:
            return None
        m = _MARKER.match(line)
        if m:
            return m.group(1), int(m.group(2))
        first = line.split(None, 1)[0]
        if first == "Step":
            self._thermo = True
            return None
        if line.startswith("Loop time"):
            self._thermo = False
            return None
        if self._thermo and first.isdigit():
            return "step", int(first)
        return None


class RunProgress:
    """A tqdm bar of a run's steps (``plan``), fed with its output.  ``options``: tqdm's keyword
    arguments (desc, position, file, disable, ...); by default it shows only on a terminal."""

    def __init__(self, plan: StepPlan, **options):
        self.plan = plan
        self.options = {"unit": "step", "unit_scale": True, "dynamic_ncols": True, "disable": None,
                        "smoothing": 0.1, **options}
        self.parser = ThermoParser()
        self.counts: dict[str, int] = {}
        self.step = plan.start
        self.bar = None

    def __enter__(self) -> "RunProgress":
        from tqdm import tqdm

        self.bar = tqdm(total=max(1, self.plan.end - self.plan.start), **self.options)
        return self

    def __exit__(self, *exc) -> None:
        self.close(success=exc[0] is None)

    def feed(self, text: str) -> None:
        for kind, value in self.parser.feed(text):
            if kind == "step":
                self.step = max(self.step, value)
            else:
                self.counts[kind] = self.counts.get(kind, 0) + 1
                rule = self.plan.markers.get(kind)
                if rule is not None:
                    self.plan.end = max(self.step, int(rule(value, self.counts[kind], self.step)))
        self._show()

    @property
    def done(self) -> int:
        return max(0, self.step - self.plan.start)

    @property
    def total(self) -> int:
        return max(1, self.plan.end - self.plan.start, self.done)

    def _show(self) -> None:
        if self.bar is None:
            return
        if self.bar.total != self.total:
            self.bar.total = self.total
        if self.done != self.bar.n:
            self.bar.update(self.done - self.bar.n)
        if self.plan.dt:
            self.bar.set_postfix_str(f"t = {self.done * self.plan.dt:.3g} of {self.total * self.plan.dt:.3g} s",
                                     refresh=False)
        self.bar.refresh()

    def close(self, success: bool = True) -> None:
        if self.bar is None:
            return
        if success:  # a run that stopped early (or looped less than estimated) has ended
            self.plan.end = self.step
            self._show()
        self.bar.close()
        self.bar = None
