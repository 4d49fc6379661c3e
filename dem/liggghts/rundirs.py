"""The two kinds of DEM run, preparation and collapse: the one place for the parameters that
name their run directories (:class:`dem.store.RunDir`) and for their directory names."""
from __future__ import annotations

from pathlib import Path

from ..store import RunDir, as_floats
from .deck import deck_identity


def prepare_params(spec, template_dir: str | None = None) -> dict:
    """Parameters that name a preparation run (``spec``: a ColumnSpec; ``template_dir``: the
    template override, else ``$DEM_TEMPLATES``)."""
    return {"kind": "prepare", "spec": spec.normalised(), **deck_identity(template_dir)}


def prepare_prefix(spec) -> str:
    """``prep-lw0.400-s1`` for the u (the names of existing stores); ``prep-z-lw0.400-s1``,
    ``prep-bent60-lw0.400-s1``, ... for other particle families."""
    label = getattr(spec, "shape_label", "")
    return f"prep-{label + '-' if label else ''}lw{spec.lw:.3f}-s{spec.seed}"


def prepare_dir(root, spec, template_dir: str | None = None) -> Path:
    return RunDir.at(root, prepare_prefix(spec), prepare_params(spec, template_dir)).path


def collapse_params(prep_name: str, gamma: float, t_collapse: float, dump_periods: int = 10,
                    tube_removal: str = "instant", contacts: dict | None = None,
                    template_dir: str | None = None, collapse_set: dict | None = None) -> dict:
    """Parameters that name a collapse run of the preparation ``prep_name`` (a contact-level
    record, the collapse's own settings, ``collapse_set`` (flat: ``{"f": 15.0}``), and a
    template override enter only when present, so the names of ordinary runs do not change)."""
    params = {"kind": "collapse", "prep": prep_name, "gamma": gamma, "t_collapse": t_collapse,
              "dump_periods": dump_periods, "tube_removal": tube_removal}
    if contacts:
        params["contacts"] = contacts
    if collapse_set:
        params["set"] = as_floats(dict(sorted(collapse_set.items())))
    params.update(deck_identity(template_dir))  # {} for the shipped templates: their names stand
    return params


def collapse_prefix(gamma: float) -> str:
    return f"collapse-g{gamma:.3f}"


def collapse_dir(prep_dir, gamma: float, t_collapse: float, dump_periods: int = 10,
                 tube_removal: str = "instant", template_dir: str | None = None,
                 collapse_set: dict | None = None) -> Path:
    prep_dir = prep_dir if isinstance(prep_dir, Path) else Path(prep_dir)
    params = collapse_params(prep_dir.name, gamma, t_collapse, dump_periods, tube_removal, template_dir=template_dir,
                             collapse_set=collapse_set)
    return RunDir.at(prep_dir, collapse_prefix(gamma), params).path
