"""The result records of the two stages, as ``result.json`` holds them: :class:`PreparationResult`
and :class:`CollapseResult`.

A record is read through :meth:`dem.store.RunDir.result` (None: the run has not finished, or an
output it needs is gone) and converted here (``load``); ``to_json`` gives the dict that
``result.json`` holds, its keys in the order the stages have always written them.  A record
written by another version may lack fields (they read as None) or carry keys this one does not
know (kept in ``extra``, written back after the others).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

from ..store import RunDir

#: The outputs that must stand beside a preparation's result.json for it to be done.
PREPARATION_OUTPUTS = ("column.restart",)
#: The same, for a collapse.
COLLAPSE_OUTPUTS = ("h.csv", "timing.json")


class _Record:
    """to_json/from_json and load for the records below (dataclasses with an ``extra`` dict)."""

    required: tuple[str, ...] = ()

    @classmethod
    def from_json(cls, record: dict):
        names = [f.name for f in fields(cls) if f.name != "extra"]
        return cls(**{n: record.get(n) for n in names}, extra={k: v for k, v in record.items() if k not in names})

    def to_json(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "extra"}
        out.update(self.extra)
        return out

    @classmethod
    def load(cls, run_dir):
        """The record of the finished run in ``run_dir`` (:meth:`RunDir.result`, with the outputs
        the stage needs), else None."""
        record = RunDir(run_dir if isinstance(run_dir, Path) else Path(run_dir)).result(*cls.required)
        return None if record is None else cls.from_json(record)


@dataclass
class PreparationResult(_Record):
    """A prepared column: the pour, the column it made, its entanglement, and the run.

    Lengths in m, volumes in m^3, times in s; ``steps`` is the step at which the preparation ended
    (its restart's), ``vib_start_steps`` the steps at which each shaking started, ``resumed_from``
    the checkpoint steps it resumed from.  ``N_*_dem``: entanglement of the final frame
    (:func:`~.poses.column_entanglement`).  The last fields are the run's (set by the stage):
    where it is, its wall seconds (this attempt's; all attempts'), the simulated seconds, the
    software and the outputs that must stand beside ``result.json``."""

    required = PREPARATION_OUTPUTS

    lw: float
    seed: int
    preset: str
    bodies: int
    bodies_inserted: int
    bodies_poured: int
    pour_count: int
    column_height_target: float
    lost_bodies: int
    steps: int
    N_mean_dem: float
    N_sym_mean_dem: float
    N_hist_dem: dict
    spheres_per_body: int
    centroid_height: float
    column_height: float
    height_ratio: float
    aspect_ratio: float
    height_ok: bool
    topups: int
    vib_start_steps: list
    t_shaken: float
    phi_f: float
    v_clump: float
    v_p: float
    dt: float
    steps_per_period: int
    resumed_from: list
    run_dir: str | None = None
    wall_seconds: float | None = None
    wall_seconds_total: float | None = None
    sim_seconds: float | None = None
    software: dict | None = None
    outputs: list | None = None
    extra: dict = field(default_factory=dict)


@dataclass
class CollapseResult(_Record):
    """A collapse at one Gamma: its settings, the fit of h/h0(t) and the run.

    ``tau`` ... ``series``: the fit of the phase series (:func:`postprocess.collapse.collapse_fit`;
    times in s from the start of the vibration), ``fit_mean`` that of the period means;
    ``collapse_set``: the collapse's own settings (:data:`~.specs.COLLAPSE_SET_KEYS`); ``h0`` in m;
    ``phi_f``, ``bodies`` and ``N_mean_dem`` are the preparation's.  The last fields are the run's
    (set by the stage), as in :class:`PreparationResult`."""

    required = COLLAPSE_OUTPUTS

    lw: float
    gamma: float
    f: float
    collapse_set: dict
    ramp: float
    tau: float | None
    tau_ci: list | None
    tau_fit: float
    beta: float
    beta_ci: list
    floor: float | None
    floor_ci: list | None
    t50: float | None
    t50_data: float | None
    model: str
    collapsed: bool
    tau_censored: bool
    tau_lower_bound: float | None
    aicc: dict
    t_record: float
    time_origin: str
    series: str
    fit_mean: dict
    phi_f: float
    bodies: int
    lost_bodies: int
    N_mean_dem: float | None
    h0: float
    sim_seconds: float
    stopped_early: bool
    resumed_from: list
    run_dir: str | None = None
    wall_seconds: float | None = None
    wall_seconds_total: float | None = None
    software: dict | None = None
    outputs: list | None = None
    extra: dict = field(default_factory=dict)
