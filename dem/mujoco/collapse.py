"""A collapse in MuJoCo of a column that LIGGGHTS prepared: the stage, its run's name and its record.

:class:`MujocoCollapse` has the LIGGGHTS collapse's life cycle and store (:class:`~dem.liggghts.stage.Stage`,
:class:`~dem.store.RunDir`, inside the preparation's directory): ``write_input`` fits the staples'
poses to the preparation's final frame (``column.vtu``, :func:`~dem.liggghts.poses.fit_poses`)
and writes ``input.json``; ``execute`` runs ``python -m dem.mujoco RUN_DIR`` there
(:mod:`dem.mujoco.driver`: relaxation and settling in the tube, the tube taken away, the plate
vibrated after the LIGGGHTS collapse's ramp; checkpoints, from which a run that is started again
on the same input resumes; frames; contacts at the Coulomb limit); ``read_results`` writes
``h.csv`` with the LIGGGHTS collapse's columns, fits it as the LIGGGHTS collapse does and returns
a :class:`MujocoCollapseResult`; ``finish`` removes the checkpoints.  The engine and its settings name the run:
``collapse-mujoco-g{gamma}-{hash}``, hashed over the LIGGGHTS collapse's parameters plus
``{"engine": "mujoco", "settings": ..., "t_settle": ...}``.
"""
from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

from .. import io
from ..errors import DemError, InputError
from ..liggghts.clump import clump_spheres
from ..liggghts.collapse import Collapse
from ..liggghts.poses import fit_poses
from ..liggghts.rundirs import collapse_params
from ..liggghts.results import CollapseResult, PreparationResult
from ..liggghts.runner import LiggghtsOutputError
from ..liggghts.specs import ColumnSpec, Material, with_collapse_set
from ..liggghts.stage import StageInput, period_steps
from ..store import RunDir
from .checkpoint import remove_checkpoints
from .coulomb import shares
from .driver import CHECKPOINT_EVERY, CONTACTS, ENGINE, IMPORT, SERIES, CollapseInput, read_engine, reset_outputs
from .model import PARAM_STATUS, SPHERE_CHAIN_PARAMS, EngineSettings, check_spec

#: The outputs that must stand beside a MuJoCo collapse's result.json for it to be done (contacts.csv
#: and frames.pvd are written too, but runs made before them stay done without them).
MUJOCO_COLLAPSE_OUTPUTS = ("h.csv", ENGINE)
#: Settling in the tube after the import (s), and the relaxation's steps within it.
T_SETTLE = 0.05
RELAX_STEPS = 200
#: EngineSettings added after the first MuJoCo runs, with the value those runs had: at that value a
#: setting does not enter the run's name, so that the earlier runs keep theirs.
LATER_SETTINGS = {"geometry": "capsules"}
#: Of the collapse set, the keys a MuJoCo collapse can honour (the rest are LIGGGHTS's contact law).
MUJOCO_SET_KEYS = ("f", "friction", "wall_friction", "tube_friction", "restitution", "plate_half_width")


class MujocoRunError(DemError):
    """``python -m dem.mujoco`` failed, timed out, or left no engine.json."""


@dataclass
class MujocoCollapseResult(CollapseResult):
    """A MuJoCo collapse: the LIGGGHTS collapse's record (its h(t) fields and fits alike) and the
    engine's own: ``engine`` ("mujoco"), ``settings`` (EngineSettings as a dict), ``overlaps``
    (penetrations over the capsule radius at the import, after the relaxation and after the
    settling, :func:`dem.mujoco.driver.overlaps`), ``h0_prep`` (the preparation's mean body
    centroid height, m), ``settle_seconds`` (s in the tube before the vibration),
    ``cpu_seconds`` (the engine's, over the attempts that made the trajectory) and ``coulomb``
    (over the vibration's chunk ends, :mod:`dem.mujoco.coulomb`: for "staple" and "plate"
    contacts, the contacts counted and the shares of them at and above the Coulomb limit)."""

    required = MUJOCO_COLLAPSE_OUTPUTS

    engine: str | None = None
    settings: dict | None = None
    overlaps: dict | None = None
    h0_prep: float | None = None
    settle_seconds: float | None = None
    cpu_seconds: float | None = None
    coulomb: dict | None = None


def engine_spec(spec: ColumnSpec, settings: EngineSettings | None = None) -> ColumnSpec:
    """``spec`` (a preparation's, with the collapse's own settings) as MuJoCo simulates it: the
    parameters of LIGGGHTS's contact law and sphere chain (``default only`` in
    :data:`~dem.mujoco.model.PARAM_STATUS`) belong to the preparation's engine and are set to their
    defaults, which :func:`~dem.mujoco.model.check_spec` reads as the engine's own law; a flat
    section (no capsule form) is refused."""
    if spec.section_width != ColumnSpec(lw=spec.lw).section_width:
        raise InputError(f"section_width = {spec.section_width!r}: a flat rod has no capsule form; the MuJoCo "
                         "engine imports round rods only")
    default_spec, default_material = ColumnSpec(lw=spec.lw), Material()
    kept = SPHERE_CHAIN_PARAMS if settings is not None and settings.geometry == "spheres" else ()
    names = [n for n, (status, _) in PARAM_STATUS.items() if status == "default only" and n not in kept]
    material = {n: getattr(default_material, n) for n in names if hasattr(default_material, n)}
    column = {n: getattr(default_spec, n) for n in names if not hasattr(default_material, n)}
    out = replace(spec, **column, material=replace(spec.material, **material))
    check_spec(out, settings)
    return out


@dataclass(frozen=True)
class MujocoOptions:
    """What a MuJoCo collapse adds to a LIGGGHTS collapse's parameters: the engine's ``settings``
    (:class:`EngineSettings`), the settling in the tube after the import (``t_settle``, s) and the
    relaxation steps within it (``relax_steps``).  All three name the run."""

    settings: EngineSettings = EngineSettings()
    t_settle: float = T_SETTLE
    relax_steps: int = RELAX_STEPS

    #: the keys of a ``[engine_settings]`` table (a campaign spec) or ``--engine-set`` (the command line)
    @staticmethod
    def keys() -> tuple[str, ...]:
        return (*(f.name for f in fields(EngineSettings)), "t_settle", "relax_steps")

    @classmethod
    def from_table(cls, table: dict | None) -> MujocoOptions:
        """The options of a table of :meth:`keys` (numbers), checked: a one-line InputError names a key
        that is not one, or a value out of its range."""
        table = dict(table or {})
        unknown = sorted(set(table) - set(cls.keys()))
        if unknown:
            raise InputError(f"engine_settings: unknown keys {unknown}; allowed {', '.join(cls.keys())}")
        kinds = {f.name: f.type for f in fields(EngineSettings)}
        for key, value in table.items():
            if kinds.get(key) in (str, "str"):
                if not isinstance(value, str):
                    raise InputError(f"engine_settings: {key} must be a string, got {value!r}")
            elif isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(f"engine_settings: {key} must be a number, got {value!r}")
        settings = {}
        for key, value in table.items():
            if key in kinds:
                if kinds[key] in (str, "str"):
                    pass
                elif kinds[key] in (int, "int"):
                    if not float(value).is_integer():
                        raise InputError(f"engine_settings: {key} must be an integer, got {value!r}")
                    value = int(value)
                else:
                    value = float(value)
                settings[key] = value
        relax = table.get("relax_steps", RELAX_STEPS)
        if not float(relax).is_integer():
            raise InputError(f"relax_steps must be an integer in [0, 1000000], got {relax!r}")
        out = cls(EngineSettings(**settings), float(table.get("t_settle", T_SETTLE)), int(relax))
        out.check()
        return out

    @classmethod
    def from_pairs(cls, items) -> MujocoOptions:
        """The options of ``KEY=VALUE`` strings (``--engine-set``), checked as :meth:`from_table`'s."""
        table = {}
        for item in items or []:
            key, sep, text = (part.strip() for part in item.partition("="))
            if not sep:
                raise InputError(f"engine-set takes KEY=VALUE, got {item!r}")
            if {f.name: f.type for f in fields(EngineSettings)}.get(key) in (str, "str"):
                table[key] = text
                continue
            try:
                table[key] = float(text)
            except ValueError:
                raise InputError(f"engine-set: {key} must be a number, got {text!r}") from None
        return cls.from_table(table)

    def check(self) -> None:
        self.settings.validate()
        if not (isinstance(self.t_settle, (int, float)) and math.isfinite(self.t_settle) and 0 <= self.t_settle <= 10):
            raise InputError(f"t_settle must be in [0, 10] s, got {self.t_settle!r}")
        if isinstance(self.relax_steps, bool) or not isinstance(self.relax_steps, int) or not 0 <= self.relax_steps <= 10**6:
            raise InputError(f"relax_steps must be an integer in [0, 1000000], got {self.relax_steps!r}")

    def identity(self) -> dict:
        """What the options add to the run's parameters."""
        settings = asdict(self.settings)
        for key, first in LATER_SETTINGS.items():  # the names of runs made before these settings stand
            if settings[key] == first:
                del settings[key]
        return {"engine": "mujoco", "settings": settings, "t_settle": float(self.t_settle),
                "relax_steps": self.relax_steps}


def mujoco_collapse_prefix(gamma: float) -> str:
    return f"collapse-mujoco-g{gamma:.3f}"


def mujoco_collapse_params(prep_name: str, gamma: float, t_collapse: float, collapse_set: dict | None,
                           options: MujocoOptions) -> dict:
    """The parameters that name a MuJoCo collapse of the preparation ``prep_name``: the LIGGGHTS
    collapse's (instant tube removal, the shipped templates) and the engine's (:meth:`MujocoOptions.identity`).
    They need no finished preparation, so that a campaign names its pending runs; no deck is
    run, so a template override does not enter them."""
    params = collapse_params(prep_name, gamma, t_collapse, collapse_set=collapse_set)
    for deck_key in ("templates", "deck_version"):  # the LIGGGHTS decks' identity: no deck runs here
        params.pop(deck_key, None)
    return {**params, **options.identity()}


def mujoco_collapse_dir(prep_dir, gamma: float, t_collapse: float, collapse_set: dict | None,
                        options: MujocoOptions) -> Path:
    """The run directory of a MuJoCo collapse, inside its preparation's ``prep_dir``."""
    prep_dir = Path(prep_dir)
    return RunDir.at(prep_dir, mujoco_collapse_prefix(gamma),
                     mujoco_collapse_params(prep_dir.name, gamma, t_collapse, collapse_set, options)).path


def check_mujoco_collapse(spec: ColumnSpec, collapse_set: dict, options: MujocoOptions,
                          tube_removal: str = "instant") -> None:
    """Refuse (one-line InputError) what the engine cannot honour in a collapse of the preparation
    ``spec`` with its own settings ``collapse_set`` (flat): a tube not taken away at once, a setting of
    LIGGGHTS's contact law, a flat rod, a restitution above the bound that static friction allows
    at these ``options``, ..."""
    from .model import contact_dampratio

    if tube_removal != "instant":
        raise InputError(f"tube_removal = {tube_removal!r}: the MuJoCo engine takes the tube away at once only "
                         "(instant)")
    for key in collapse_set:
        if key not in MUJOCO_SET_KEYS:
            raise InputError(f"collapse_set: {key} is a parameter of LIGGGHTS's contact law; a MuJoCo collapse "
                             f"may set {', '.join(MUJOCO_SET_KEYS)}")
    options.check()
    model_spec = engine_spec(with_collapse_set(spec, collapse_set), options.settings)
    contact_dampratio(model_spec.material.restitution, options.settings, options.settings.dt(model_spec.f))


class MujocoCollapse(Collapse):
    """Collapse a LIGGGHTS-prepared column at ``gamma`` in MuJoCo (see the module's docstring).

    ``prep_dir``, ``spec``, ``gamma``, ``t_collapse``, ``collapse_set``: as for the LIGGGHTS
    collapse (the collapse set limited to :data:`MUJOCO_SET_KEYS`; the spec's restitution must be
    one MuJoCo honours with static friction, <= 0.34 at the default settings); the tube is taken
    away at once, after ``t_settle`` s in it (``relax_steps`` of relaxation first).
    ``settings``: the engine's (:class:`EngineSettings`); ``timeout``: wall seconds for the engine
    process (None: none); ``checkpoint_every``: simulated seconds between the engine's checkpoints
    (0: none), from which an interrupted run resumes to the same trajectory.
    """

    record = MujocoCollapseResult

    def __init__(self, prep_dir, spec: ColumnSpec, gamma: float, t_collapse: float | None = None,
                 collapse_set: dict | None = None, settings: EngineSettings | None = None,
                 t_settle: float = T_SETTLE, relax_steps: int = RELAX_STEPS, timeout: float | None = None,
                 checkpoint_every: float = CHECKPOINT_EVERY):
        super().__init__(prep_dir, spec, gamma, t_collapse, collapse_set=collapse_set,
                         checkpoint_every=checkpoint_every, timeout=timeout)
        self.settings = EngineSettings() if settings is None else settings
        self.t_settle = t_settle
        self.relax_steps = relax_steps

    @property
    def deck(self) -> str:  # the step names of a failure record: "mujoco-collapse: execute", ...
        return "mujoco-collapse"

    def check(self) -> None:
        super().check()
        check_mujoco_collapse(self.spec, self.collapse_set, self.options)

    @property
    def model_spec(self) -> ColumnSpec:
        """The spec the engine simulates (:func:`engine_spec` of the collapse's)."""
        return engine_spec(self.collapse_spec, self.settings)

    @property
    def options(self) -> MujocoOptions:
        return MujocoOptions(self.settings, self.t_settle, self.relax_steps)

    def location(self):
        super().location()  # the preparation must be finished, and its plate and column this collapse's
        params = mujoco_collapse_params(self.prep_dir.name, self.gamma, self.t_collapse, self.collapse_set,
                                        self.options)
        return self.prep_dir, mujoco_collapse_prefix(self.gamma), params

    # the engine
    def engine_binary(self) -> str:
        try:
            import mujoco  # noqa: F401
        except ImportError:
            raise InputError("the MuJoCo engine needs the mujoco package: pip install 'dem-entangled[mujoco]'") from None
        return sys.executable

    def engine_software(self, exe: str) -> dict:
        import mujoco

        return {"mujoco": mujoco.__version__, "python": exe}

    # the three steps
    def write_input(self, run: RunDir) -> StageInput:
        """``input.json``: the spec, the poses fitted to the preparation's column.vtu, the settings
        and the protocol (the LIGGGHTS collapse's ramp and record length, in whole periods; frames
        every ``dump_periods``).  An earlier attempt's outputs are removed, and its checkpoints and
        frames too unless it simulated the same input (the engine then resumes from them)."""
        from postprocess.vtk import read_frame

        spec = self.model_spec
        (run.path / "h.csv").unlink(missing_ok=True)  # an earlier attempt's: it may not be taken for this one's
        frame = read_frame(self.prep_dir / "column.vtu")
        template = clump_spheres(self.prep_spec)[:, :3]
        _, pos, quat, rms = fit_poses(frame.points, frame.atom_id, frame.body, template)
        if rms.max() > 1e-3 * spec.D:
            raise LiggghtsOutputError(f"{self.prep_dir}: the staples' pose fit leaves {rms.max():.3g} m: "
                             "column.vtu is not this preparation's clumps")
        ramp = spec.ramp_periods / spec.f
        # the LIGGGHTS collapse's record: whole periods covering the ramp and t_collapse, in whole chunks
        chunks = math.ceil(period_steps(spec, ramp + self.t_collapse) / (spec.chunk_periods * spec.steps_per_period))
        periods = chunks * spec.chunk_periods
        tube_height = float(pos[:, 2].max()) + spec.w
        inp = CollapseInput(spec=spec.normalised(), positions=pos.tolist(), quaternions=quat.tolist(),
                            settings=asdict(self.settings), gamma=float(self.gamma), ramp=ramp, periods=periods,
                            chunk_periods=spec.chunk_periods, stop_fraction=spec.stop_fraction,
                            t_settle=float(self.t_settle), relax_steps=self.relax_steps,
                            tube_height=tube_height, dump_periods=int(self.dump_periods),
                            checkpoint_every=float(self.checkpoint_every))
        reset_outputs(run.path, inp)
        inp.write(run.path)
        return StageInput("input.json", reading={"ramp": ramp, "periods": periods})

    def execute(self, run: RunDir, written: StageInput, exe: str | None = None) -> None:
        """``python -m dem.mujoco RUN_DIR`` in the run directory (its output in stdout.txt)."""
        args = [exe or sys.executable, "-m", "dem.mujoco", str(run.path)]
        with open(run.path / "stdout.txt", "w") as out:
            try:
                proc = subprocess.run(args, cwd=run.path, stdout=out, stderr=subprocess.STDOUT,
                                      timeout=self.timeout, check=False)
            except subprocess.TimeoutExpired:
                raise MujocoRunError(f"{run.path}: the MuJoCo engine timed out after {self.timeout:g} s") from None
        if proc.returncode != 0:
            lines = (run.path / "stdout.txt").read_text(errors="replace").strip().splitlines()
            raise MujocoRunError(f"{run.path}: the MuJoCo engine exited with code {proc.returncode}"
                                 + (f": {lines[-1]}" if lines else ""))

    def read_results(self, run: RunDir, written: StageInput) -> MujocoCollapseResult:
        return read_mujoco_collapse(run.path, self.prep, written.reading["ramp"], written.reading["periods"])

    def finish(self, run: RunDir) -> None:
        """The run is whole and recorded: its checkpoints are of no more use."""
        remove_checkpoints(run.path)


def read_mujoco_collapse(run_dir, prep: PreparationResult, ramp: float, periods: int) -> MujocoCollapseResult:
    """Read a finished MuJoCo collapse (engine.json, h_series.csv, import.json, contacts.csv),
    write ``h.csv`` (the LIGGGHTS collapse's columns: t, h_over_h0 (period means),
    h_phase_over_h0, bodies; lost bodies count as height 0), fit it as the LIGGGHTS collapse is
    fitted and add the shares of contacts at the Coulomb limit (:func:`dem.mujoco.coulomb.shares`)."""
    import pandas as pd

    from postprocess.collapse import collapse_fit

    run_dir = Path(run_dir)
    engine = read_engine(run_dir)
    if engine is None:
        raise MujocoRunError(f"{run_dir}: the MuJoCo engine left no {ENGINE}: the run did not finish")
    inp = io.read_json(run_dir / "input.json")
    rows = pd.read_csv(run_dir / SERIES)
    n0, h0 = int(engine["bodies"]), float(engine["h0"])
    if not h0 > 0:
        raise MujocoRunError(f"{run_dir}: h0 = {h0!r} m: the column is not on the plate")
    if int(rows["bodies"].iloc[-1]) < 0.5 * n0:
        raise MujocoRunError(f"{run_dir}: runaway pile: {n0 - int(rows['bodies'].iloc[-1])} of {n0} staples lost "
                             "(enlarge plate_half_width if the pile spreads off the plate)")
    vib = rows[rows["period"] >= 1]
    series = pd.DataFrame({"t": vib["t"].to_numpy(),
                           "h_over_h0": (vib["h_mean"] * vib["bodies"] / n0 / h0).to_numpy()})
    series["h_phase_over_h0"] = (vib["h_phase"] * vib["bodies"] / n0 / h0).to_numpy()
    series["bodies"] = vib["bodies"].to_numpy().astype(float)
    io.write_csv(run_dir / "h.csv", series)
    fit = collapse_fit(series, "phase")
    mean_fit = collapse_fit(series, "mean")
    spec = inp["spec"]
    record = {
        "lw": spec["lw"], "gamma": inp["gamma"], "f": spec["f"],
        "collapse_set": RunDir(run_dir).params().get("set", {}), "ramp": ramp,
        **fit,
        "fit_mean": {k: mean_fit[k] for k in ("tau", "tau_ci", "tau_fit", "beta", "floor", "t50", "model",
                                               "tau_censored", "series")},
        "phi_f": prep.phi_f, "bodies": prep.bodies, "lost_bodies": n0 - int(rows["bodies"].iloc[-1]),
        "N_mean_dem": prep.N_mean_dem, "h0": h0, "sim_seconds": engine["sim_seconds"],
        "stopped_early": engine["periods"] < periods, "resumed_from": engine.get("resumed_from", []),
        "run_dir": str(run_dir),
        "engine": "mujoco", "settings": inp["settings"], "overlaps": io.read_json(run_dir / IMPORT),
        "h0_prep": prep.centroid_height, "settle_seconds": engine["settle_seconds"],
        "cpu_seconds": engine["cpu_seconds"], "coulomb": shares(pd.read_csv(run_dir / CONTACTS)),
    }
    return MujocoCollapseResult.from_json(record)


def mujoco_collapse(prep_dir, spec: ColumnSpec, gamma: float, t_collapse: float | None = None,
                    collapse_set: dict | None = None, settings: EngineSettings | None = None,
                    t_settle: float = T_SETTLE, relax_steps: int = RELAX_STEPS, timeout: float | None = None,
                    on_wait=None, checkpoint_every: float = CHECKPOINT_EVERY) -> MujocoCollapseResult:
    """Collapse the LIGGGHTS-prepared column in ``prep_dir`` at ``gamma`` in MuJoCo; the result record
    (see :class:`MujocoCollapse`)."""
    return MujocoCollapse(prep_dir, spec, gamma, t_collapse, collapse_set, settings, t_settle, relax_steps,
                          timeout, checkpoint_every).run(on_wait=on_wait)
