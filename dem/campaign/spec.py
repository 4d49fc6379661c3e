"""A campaign's spec (a TOML file) and its ONE expansion into runs.

Every consumer of a spec goes through :func:`expand`: the Dask driver, ``status``,
the task list, ``campaign task --index`` and the SLURM arrays of ``sbatch``, so that
they cannot disagree about which runs a campaign has, in which order, or with
which record length.
"""
from __future__ import annotations

import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .. import checks
from ..errors import InputError
from ..liggghts.params import SEED_MAX, parse_overrides
from ..liggghts.specs import check_collapse_set, check_gamma, check_tube_removal, column_spec, with_collapse_set
from ..liggghts.rundirs import collapse_dir, prepare_dir

SPEC_KEYS = {"name", "preset", "shapes", "gammas", "f", "replicas", "seed", "t_collapse", "t_collapse_at",
             "tube_removal", "overrides", "collapse_overrides", "store", "engine", "engine_settings"}
#: The engines a campaign's collapses may run in (its preparations are LIGGGHTS's).
ENGINES = ("liggghts", "mujoco")
MAX_SHAPES = 10_000  # entries a {start, stop, step} range may expand to
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,99}")  # a campaign's name: safe in paths and job scripts


@dataclass
class CampaignSpec:
    name: str
    shapes: list  # l/w values (u-particles), or tables {shape = "z", lw = 0.4, angle = ...}
    gammas: list[float]
    preset: str = "quick"
    f: float = 30.0
    replicas: int = 1
    seed: int = 1
    t_collapse: float | None = None
    t_collapse_at: dict = field(default_factory=dict)  # {gamma: seconds}
    tube_removal: str = "instant"
    overrides: dict = field(default_factory=dict)
    #: the collapses' own settings (specs.COLLAPSE_SET_KEYS: f, friction, tangential, ...), applied to
    #: preparations made without them: a hypothesis tested on the same prepared packings
    collapse_overrides: dict = field(default_factory=dict)
    store: str | None = None
    #: the engine of the collapses (ENGINES); "mujoco" collapses the LIGGGHTS-prepared packings with
    #: rigid capsules (dem.mujoco), with ``engine_settings`` (MujocoOptions.keys())
    engine: str = "liggghts"
    engine_settings: dict = field(default_factory=dict)

    @classmethod
    def from_toml(cls, path) -> "CampaignSpec":
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise InputError(f"campaign spec {path}: no such file") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"campaign spec {path}: not valid TOML ({exc})") from None
        except OSError as exc:
            raise InputError(f"campaign spec {path}: cannot be read ({exc.strerror or exc})") from None
        unknown = set(data) - SPEC_KEYS
        if unknown:
            raise InputError(f"campaign spec {path}: unknown keys {sorted(unknown)}; allowed {sorted(SPEC_KEYS)}")
        for key in ("name", "shapes", "gammas"):
            if key not in data:
                raise InputError(f"campaign spec {path}: {key} is required")
        shapes = data["shapes"]
        if isinstance(shapes, dict):
            if set(shapes) != {"start", "stop", "step"}:
                raise InputError(f"shapes must be a list or {{start, stop, step}}, got {shapes!r}")
            start, stop = (checks.finite(f"shapes.{k}", shapes[k]) for k in ("start", "stop"))
            step = checks.positive("shapes.step", shapes["step"])
            n = math.floor((stop - start) / step + 1e-9) + 1
            if not 1 <= n <= MAX_SHAPES:
                raise InputError(f"shapes: {{start, stop, step}} must give 1 to {MAX_SHAPES} values, got {n}")
            shapes = [round(start + k * step, 10) for k in range(n)]
        data = {**data, "shapes": shapes}
        shapes = data["shapes"]
        if not isinstance(shapes, list):
            raise InputError(f"shapes must be a list (of l/w values or shape tables) or {{start, stop, step}}, "
                             f"got {shapes!r}")
        shapes = [float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else x for x in shapes]
        spec = cls(name=_typed(data, "name", str), shapes=shapes, gammas=_typed(data, "gammas", list),
                   preset=_typed(data, "preset", str, "quick"), f=_typed(data, "f", float, 30.0),
                   replicas=_typed(data, "replicas", int, 1), seed=_typed(data, "seed", int, 1),
                   t_collapse=_typed(data, "t_collapse", float),
                   t_collapse_at=_records(data.get("t_collapse_at", {})),
                   tube_removal=_typed(data, "tube_removal", str, "instant"),
                   overrides=_typed(data, "overrides", dict, {}),
                   collapse_overrides=_typed(data, "collapse_overrides", dict, {}),
                   store=_typed(data, "store", str), engine=_typed(data, "engine", str, "liggghts"),
                   engine_settings=_typed(data, "engine_settings", dict, {}))
        spec.validate()
        return spec

    def validate(self) -> None:
        if not (isinstance(self.name, str) and NAME.fullmatch(self.name)):
            raise InputError(f"name must be 1 to 100 letters, digits, '_', '-', '.' or '+' starting with a letter "
                             f"or digit (it names the store and the report), got {self.name!r}")
        if self.store is not None and not (isinstance(self.store, str) and self.store.strip()):
            raise InputError(f"store must be a non-empty path, got {self.store!r}")
        if not self.shapes or not self.gammas:
            raise InputError("shapes and gammas must not be empty")
        repeated = sorted({g for g in self.gammas if self.gammas.count(g) > 1})
        if repeated:
            raise InputError(f"gammas must not repeat a value (each Gamma is one run per fill), got "
                             f"{', '.join(f'{g:g}' for g in repeated)} twice or more")
        most = max(SEED_MAX - self.seed + 1, 1)  # replica r is prepared with seed + r <= SEED_MAX
        if not 1 <= self.replicas <= most:
            raise InputError(f"replicas must be an integer in [1, {most}] (seed + replicas - 1 <= {SEED_MAX}, "
                             f"the largest pour seed), got {self.replicas} with seed {self.seed}")
        for g in self.gammas:
            check_gamma(g)
        if self.t_collapse is not None and not (math.isfinite(self.t_collapse) and self.t_collapse > 0):
            raise InputError(f"t_collapse must be > 0 s, got {self.t_collapse!r}")
        for g, t in self.t_collapse_at.items():
            if g not in self.gammas:
                raise InputError(f"t_collapse_at names gamma {g:g}, which is not in gammas {self.gammas}")
            if not (math.isfinite(t) and t > 0):
                raise InputError(f"t_collapse_at[{g:g}] must be > 0 s, got {t!r}")
        check_tube_removal(self.tube_removal)
        self.check_engine()
        collapse_set = self.collapse_set()
        seen = {}
        for lw, shape in self.particles():  # validates lw, the shapes, f, preset and every override
            cs = self.column(lw, 0, shape)
            with_collapse_set(cs, collapse_set)
            if self.engine == "mujoco":
                from ..mujoco.collapse import check_mujoco_collapse

                check_mujoco_collapse(cs, collapse_set, self.engine_options(), self.tube_removal)
            key = json.dumps(cs.normalised(), sort_keys=True, default=str)
            if key in seen:
                raise InputError(f"shapes must not repeat a particle (its runs would be counted twice): "
                                 f"{seen[key]!r} and {self._entry(lw, shape)!r} are the same")
            seen[key] = self._entry(lw, shape)

    @staticmethod
    def _entry(lw: float, shape: dict):
        return lw if not shape else {**shape, "lw": lw}

    def particles(self) -> list[tuple[float, dict]]:
        """``(lw, shape)`` of each entry of ``shapes``: a number is a u at that l/w ({});
        a table gives its family (``shape``, with ``angle``, ``arc_angle``, ``arc_segments``,
        ``vertices`` as it needs) and its ``lw`` (0 for a polyline, which fixes its own)."""
        from ..geometry import family_lw
        from ..liggghts.params import PARAM
        from ..liggghts.specs import normalised_shape_spec

        out = []
        for entry in self.shapes:
            if isinstance(entry, dict):
                rest = {k: v for k, v in entry.items() if k != "lw"}
                try:
                    lw = family_lw(rest.get("shape"), entry.get("lw"))
                except InputError as exc:
                    raise InputError(f"shapes: {entry!r}: {exc}") from None
                out.append((PARAM["lw"].parse(lw), normalised_shape_spec(rest)))
            elif isinstance(entry, (int, float)) and not isinstance(entry, bool):
                out.append((float(entry), {}))
            else:
                raise InputError(f"shapes: each entry is an l/w or a table {{shape = ..., lw = ...}}, got {entry!r}")
        return out

    def record(self, gamma: float, column=None) -> float | None:
        """Seconds of record at ``gamma``: ``t_collapse_at``, else ``t_collapse``, else the
        column's own (``column``: its ColumnSpec; None when not given)."""
        if gamma in self.t_collapse_at:
            return self.t_collapse_at[gamma]
        if self.t_collapse is not None:
            return self.t_collapse
        return None if column is None else column.t_collapse

    def root(self, root=None) -> Path:
        """The run store: ``root`` if given, else the spec's ``store``, else ``runs/<name>``."""
        return Path(root or self.store or os.path.join("runs", self.name))

    def column(self, lw: float, replica: int, shape: dict | None = None):
        """The ColumnSpec of a preparation: l/w, replica and particle family (None: the u)."""
        if "f" in self.overrides:
            raise InputError("f is a key of the spec itself, not of [overrides]")
        return column_spec(lw, self.seed + replica, self.preset, shape=shape, f=self.f,
                           **parse_overrides(self.overrides))

    def check_engine(self) -> None:
        """The engine and its settings (one-line InputErrors); a MuJoCo campaign's columns are checked
        in :meth:`validate` (:func:`~dem.mujoco.collapse.check_mujoco_collapse`)."""
        if self.engine not in ENGINES:
            raise InputError(f"engine must be one of {', '.join(ENGINES)}, got {self.engine!r}")
        if self.engine == "liggghts":
            if self.engine_settings:
                raise InputError("engine_settings are the MuJoCo engine's; a LIGGGHTS campaign (engine = "
                                 "\"liggghts\") takes none")
            return
        self.engine_options()  # the checks against each column are in validate()

    def engine_options(self):
        """The MuJoCo collapses' options (:class:`dem.mujoco.collapse.MujocoOptions`), or None for LIGGGHTS."""
        if self.engine != "mujoco":
            return None
        from ..mujoco.collapse import MujocoOptions

        return MujocoOptions.from_table(self.engine_settings)

    def collapse_set(self) -> dict:
        """The collapses' own settings, checked and flat (:func:`~..liggghts.specs.check_collapse_set`)."""
        return check_collapse_set(self.collapse_overrides)

    def settings(self) -> str:
        """What sets this campaign apart from others: its preset and overrides, one line."""
        parts = [f"{self.preset}"] + [f"{k}={v:g}" if isinstance(v, (int, float)) else f"{k}={v}"
                                      for k, v in sorted(self.overrides.items())]
        if self.t_collapse is not None:
            parts.append(f"t_collapse={self.t_collapse:g}")
        for g, t in sorted(self.t_collapse_at.items()):
            parts.append(f"t_collapse(Γ={g:g})={t:g}")
        if self.tube_removal != "instant":
            parts.append(f"tube_removal={self.tube_removal}")
        for k, v in self.collapse_set().items():
            parts.append(f"collapse {k}={v:g}" if isinstance(v, float) else f"collapse {k}={v}")
        if self.engine != "liggghts":
            parts.append(f"engine {self.engine}")
            parts += [f"{self.engine} {k}={v:g}" for k, v in sorted(self.engine_settings.items())]
        return ", ".join(parts)


def _typed(data: dict, key: str, kind, default=None):
    """``data[key]`` (or ``default``) as ``kind``: float, int (a whole number), str, dict, or
    list (of numbers); a value of another type is a one-line InputError naming the key."""
    value = data.get(key, default)
    if value is None:
        return None
    ok = {float: lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
          int: lambda v: isinstance(v, int) and not isinstance(v, bool)
          or isinstance(v, float) and v.is_integer(),
          str: lambda v: isinstance(v, str), dict: lambda v: isinstance(v, dict),
          list: lambda v: isinstance(v, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                      for x in v)}[kind](value)
    if not ok:
        what = {float: "a number", int: "an integer", str: "a string", dict: "a table",
                list: "a list of numbers"}[kind]
        raise InputError(f"{key} must be {what}, got {value!r}")
    return {float: float, int: int, list: lambda v: [float(x) for x in v]}.get(kind, lambda v: v)(value)


def _records(table) -> dict:
    """``t_collapse_at`` of a spec: {"1.5" = 40.0} as {1.5: 40.0} (the seconds must be numbers:
    true or "40" is refused)."""
    if not isinstance(table, dict):
        raise InputError(f"t_collapse_at must be a table of gamma = seconds, got {table!r}")
    out = {}
    for k, v in table.items():
        try:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise TypeError
            out[float(k)] = float(v)
        except (TypeError, ValueError):
            raise InputError(f"t_collapse_at: {k!r} = {v!r} is not gamma = seconds") from None
    return out


# ---------------------------------------------------------------- the runs
@dataclass(frozen=True)
class Run:
    """One run of a campaign.

    ``index``: its task index (``campaign task --index``); ``prep``: the index of its
    preparation (its own, for a preparation); ``column``: the ColumnSpec of its
    preparation; ``t_collapse``: a collapse's record, s (:meth:`CampaignSpec.record`,
    resolved against the column); ``gamma_index``: a collapse's place in the spec's gammas
    (its SLURM array).
    """

    index: int
    kind: str  # "prepare" or "collapse"
    lw: float
    replica: int
    prep: int
    column: object = field(repr=False, compare=False)
    shape: str = "u"  # the particle family's label ("u", "z", "bent60", ...)
    gamma: float | None = None
    gamma_index: int | None = None
    t_collapse: float | None = None
    tube_removal: str = "instant"
    collapse_set: dict = field(default_factory=dict, compare=False)  # a collapse's own settings (flat)
    engine: str = "liggghts"  # a collapse's engine (ENGINES)
    engine_options: object = field(default=None, compare=False)  # a MuJoCo collapse's MujocoOptions

    def prep_dir(self, root) -> Path:
        """Where this run's preparation lives in the store ``root``."""
        return prepare_dir(root, self.column)

    def run_dir(self, root, prep_dir=None) -> Path:
        """Where this run lives in the store ``root`` (``prep_dir``: its preparation's, if known)."""
        if prep_dir is None:
            prep_dir = self.prep_dir(root)
        if self.kind == "prepare":
            return prep_dir
        if self.engine == "mujoco":
            from ..mujoco.collapse import mujoco_collapse_dir

            return mujoco_collapse_dir(prep_dir, self.gamma, self.t_collapse, self.collapse_set, self.engine_options)
        return collapse_dir(prep_dir, self.gamma, self.t_collapse, tube_removal=self.tube_removal,
                            collapse_set=self.collapse_set)

    @property
    def record(self):
        """The class of the run's result record (its ``required`` outputs say when it is done)."""
        from ..liggghts.results import CollapseResult, PreparationResult

        if self.kind == "prepare":
            return PreparationResult
        if self.engine == "mujoco":
            from ..mujoco.collapse import MujocoCollapseResult

            return MujocoCollapseResult
        return CollapseResult

    def describe(self) -> dict:
        """The run as the task list gives it: kind, lw, replica (and gamma for a collapse)."""
        d = {"kind": self.kind, "lw": self.lw, "replica": self.replica}
        if self.shape != "u":
            d["shape"] = self.shape
        if self.kind == "collapse":
            d["gamma"] = self.gamma
            if self.engine != "liggghts":
                d["engine"] = self.engine
        return d


def expand(spec: CampaignSpec) -> list[Run]:
    """The campaign's runs, in task order: every preparation (l/w, then replica), then every
    collapse (by preparation, then Gamma in the spec's order)."""
    preps, collapses = [], []
    n_prep = len(spec.shapes) * spec.replicas  # the collapses are numbered after every preparation
    collapse_set = spec.collapse_set()
    options = spec.engine_options()
    for lw, shape in spec.particles():
        for r in range(spec.replicas):
            column = spec.column(lw, r, shape)
            label = column.shape_label or "u"
            i = len(preps)
            preps.append(Run(i, "prepare", lw, r, i, column, label))
            for k, g in enumerate(spec.gammas):
                collapses.append(Run(n_prep + len(collapses), "collapse", lw, r, i, column, label, g, k,
                                     spec.record(g, column), spec.tube_removal, collapse_set, spec.engine,
                                     options))
    return preps + collapses


def preparations(runs: list[Run]) -> list[tuple[Run, list[Run]]]:
    """``(preparation, its collapses)`` pairs, in the order of the preparations."""
    by_prep: dict[int, list[Run]] = {}
    for run in runs:
        if run.kind == "collapse":
            by_prep.setdefault(run.prep, []).append(run)
    return [(run, by_prep.get(run.index, [])) for run in runs if run.kind == "prepare"]
