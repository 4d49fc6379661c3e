"""What defines a DEM column: its material, particle, geometry and protocol (:class:`ColumnSpec`).

SI units throughout (m, s, kg, Pa).  The u-particle follows the experiment:
backbone w = 1.17 cm between arm centre lines, rod diameter D = w / 14, steel
density 7850 kg/m^3; the Young's modulus is reduced (default 1e7 Pa) to keep
the time step affordable.  Every parameter's type, unit and allowed range is
one table, :data:`~.params.PARAMS`; the presets are in :mod:`.presets`.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

from ..errors import InputError
from ..geometry import SHAPES, make_shape, parse_vertices, shape_spec
from ..store import as_floats
from .params import GAMMA_RANGE, PARAM, PARAMS, parse_overrides
from .presets import PRESETS

#: Gravitational acceleration, m/s^2 (Gamma = A omega^2 / G; the decks' ``fix gravity``).
G = 9.81
#: Speed at which the tube rises with ``tube_removal = "lift"``, m/s.
LIFT_SPEED = 0.05
#: How a collapse removes the tube: at once, lifted at LIFT_SPEED, or kept (the shaking in the tube goes on)
TUBE_REMOVALS = ("instant", "lift", "kept")

#: The most steps one LIGGGHTS `run` command takes (a 32-bit count).
MAX_RUN_STEPS = 2**31 - 1


@dataclass(frozen=True)
class Material:
    """Contact and bulk properties (Hertz-Mindlin with tangential history)."""

    density: float = 7850.0  # steel, kg/m^3
    youngs: float = 1.0e7  # reduced Young's modulus, Pa
    poisson: float = 0.3
    restitution: float = 0.5
    friction: float = 0.5  # particle-particle
    wall_friction: float = 0.5  # particle-plate
    tube_friction: float = 0.5  # particle-container
    rolling_friction: float = 0.0  # coefficient of rolling resistance (EPSD2), every pair; 0 = none
    tangential: str = "history"  # LIGGGHTS tangential model: "history" (Mindlin spring) or "no_history"
    normal: str = "hertz"  # LIGGGHTS normal model: "hertz", or "hooke/stiffness" (constant kn, kt)
    hooke_velocity: float = 0.1  # hooke/stiffness: impact speed (m/s) at which kn matches Hertz's overlap
    kt_over_kn: float = 0.0  # hooke/stiffness: kt / kn; 0 = Hertz-Mindlin's 3 (1 - nu) / (2 - nu)


@dataclass(frozen=True)
class ColumnSpec:
    """Everything that defines a prepared column (and its run directory)."""

    lw: float
    seed: int = 1
    preset: str = "quick"
    w: float = 0.0117  # backbone length between arm centre lines, m
    d_over_w: float = 1.0 / 14.0  # rod diameter / w
    spacing: float = 1.0  # sphere spacing along the centre line, in D
    section_thickness: float = 1.0  # sphere diameter, in D (the rod's thickness normal to the u's plane)
    section_width: float = 1.0  # in D, within the u's plane; > thickness: a flat rod of parallel sphere chains
    tube_diameter: float = 2.3 * 0.0117  # m
    column_height: float = 1.4 * 0.0117  # target packed height h0, m
    phi_guess: float = 0.2  # packing fraction used to size the pour
    f: float = 30.0  # Hz
    gamma_prep: float = 2.0
    t_prep: float = 0.3  # s of in-tube shaking
    t_collapse: float = 1.0  # s of free-standing vibration after the ramp
    t_settle: float = 0.15  # s after the last wave
    t_rest: float = 0.1  # s at rest after shaking
    ramp_periods: int = 10
    stop_fraction: float = 0.25  # a collapse run stops once h/h0 falls below this
    chunk_periods: int = 5  # how often (in periods) a collapse checks its stop rule; the runs a first shaking is split into
    plate_half_width: float = 0.1  # m
    material: Material = field(default_factory=Material)
    #: the particle's family (dem.geometry.shape_spec): {} for the u; e.g. {"shape": "z"},
    #: {"shape": "bent", "angle": 60}, {"shape": "c", "arc_angle": 180}, {"shape": "polyline",
    #: "vertices": [[0, 4.76], [0, 0], [14, 0], [14, 4.76]]} (vertices in D; lw then does not apply)
    shape_spec: dict = field(default_factory=dict)
    dt_fraction: float = 0.2  # of the Rayleigh time (the quick preset's; the paper preset's is 0.1)
    # preparation to the target height (docs/dem-validity.md, section 3.1): phi_prep > 0 pours the number of
    # bodies that fills column_height at this packing fraction (instead of pouring to column_height, which
    # the shaking then compacts); height_tolerance > 0 then tops up (pour to the target, shake t_topup s)
    # until the prepared height is within this fraction of column_height, at most max_topups times
    phi_prep: float = 0.0
    height_tolerance: float = 0.0
    t_topup: float = 2.0  # s of shaking after each top-up
    max_topups: int = 4
    prep_dump_periods: int = 0  # > 0: frames of the preparation every this many periods (for N(t))

    def validate(self) -> None:
        """Every parameter against :data:`PARAMS`, then the checks across parameters."""
        for p in PARAMS:
            p.parse(getattr(self.material if p.material else self, p.name))
        if self.section_width < self.section_thickness:
            raise InputError(f"section_width must be >= section_thickness = {self.section_thickness:g} D, "
                             f"got {self.section_width:g}")
        if self.spacing > 2.0 * self.section_thickness:
            raise InputError(f"spacing must be <= 2 x section_thickness = {2 * self.section_thickness:g} D "
                             f"(spheres must touch), got {self.spacing:g}")
        if self.column_height < self.D:
            raise InputError(f"column_height must be >= D = {self.D:.4g} m, got {self.column_height:g}")
        if self.plate_half_width < self.tube_diameter:
            raise InputError(f"plate_half_width must be >= the tube diameter {self.tube_diameter:g} m, "
                             f"got {self.plate_half_width:g}")
        for key in ("t_prep", "t_collapse", "t_topup", "t_settle", "t_rest"):  # LIGGGHTS's `run N` takes N < 2^31
            most = (MAX_RUN_STEPS - (self.ramp_periods + 1) * self.steps_per_period) * self.dt
            if getattr(self, key) > most:
                raise InputError(f"{key} must be at most {most:.4g} s (2^31 - 1 time steps of {self.dt:.3g} s, "
                                 f"LIGGGHTS's limit for one run), got {getattr(self, key):g}")
        m, plain = self.material, Material()
        if m.normal == "hertz":
            for key in ("hooke_velocity", "kt_over_kn"):
                if getattr(m, key) != getattr(plain, key):
                    raise InputError(f"{key} applies only with normal=hooke/stiffness (normal is hertz)")
        if self.shape_spec:
            if not isinstance(self.shape_spec, dict) or self.shape_spec.get("shape") not in SHAPES:
                raise InputError(f"shape must be one of {', '.join(SHAPES)}, got {self.shape_spec!r}")
            if self.section_width > self.section_thickness:
                raise InputError("section_width > section_thickness (a flat rod) is implemented for the u only, "
                                 f"got shape {self.shape_spec['shape']!r}")
        # the u's width across its arms (w + D); another family's: its bounding circle (building the shape
        # makes a bad angle or polyline a one-line InputError)
        extent = self.w + self.D if not self.shape_spec else 2 * self.shape.bounding_radius + self.D
        if self.tube_diameter < 1.2 * extent:
            raise InputError(f"tube_diameter must be >= {1.2 * extent:.4g} m (1.2 x the particle's width), "
                             f"got {self.tube_diameter:g}")

    # ------------------------------------------------------------ derived
    @property
    def D(self) -> float:
        return self.w * self.d_over_w

    @property
    def shape(self):
        """The particle in SI units (m): the u, or the family of :attr:`shape_spec`."""
        spec = dict(self.shape_spec)
        kind = spec.pop("shape", "u")
        return make_shape(kind, lw=None if kind == "polyline" else self.lw, D=self.D, W=self.w, **spec)

    @property
    def shape_label(self) -> str:
        """A short name of the particle's family for run names: "" for the u, else e.g.
        "z", "bent60", "c180", "poly-<digest>"."""
        return shape_label(self.shape_spec)

    @property
    def dt(self) -> float:
        """Time step: an integer number of steps per vibration period, and at
        most ``dt_fraction`` of the Rayleigh time of one sphere."""
        return 1.0 / (self.f * self.steps_per_period)

    @property
    def rayleigh_time(self) -> float:
        m = self.material
        shear = m.youngs / (2 * (1 + m.poisson))
        r = self.section_thickness * self.D / 2  # the clump's spheres
        return math.pi * r * math.sqrt(m.density / shear) / (0.1631 * m.poisson + 0.8766)

    @property
    def steps_per_period(self) -> int:
        return int(math.ceil(1.0 / (self.f * self.dt_fraction * self.rayleigh_time)))

    def amplitude(self, gamma: float) -> float:
        """Displacement amplitude A = Gamma g / omega^2 (m)."""
        return gamma * G / (2 * math.pi * self.f) ** 2

    def normalised(self) -> dict:
        """Parameters as plain JSON types (floats for every number).  Parameters
        added after stores existed are left out at their defaults, so adding a
        parameter never renames (and so never invalidates) existing runs."""
        d = as_floats(asdict(self))
        for key, default in ADDED_LATER.items():
            *outer, last = key.split(".")
            sub = d
            for k in outer:
                sub = sub[k]
            if sub.get(last) == default:
                del sub[last]
        return d


#: Parameters added after run stores existed, with the defaults they are left out at.
ADDED_LATER = {"section_thickness": 1.0, "section_width": 1.0, "material.rolling_friction": 0.0,
               "phi_prep": 0.0, "height_tolerance": 0.0, "t_topup": 2.0, "max_topups": 4.0,
               "prep_dump_periods": 0.0, "material.tangential": "history", "shape_spec": {},
               "material.normal": "hertz", "material.hooke_velocity": 0.1, "material.kt_over_kn": 0.0}


# ------------------------------------------------------------ a collapse's own settings
#: A collapse's own settings, its **collapse set**: parameters that a collapse may set apart from its
#: preparation, so that a hypothesis is tested on the same prepared packing (docs/dem-validity.md,
#: section 3): the vibration frequency, the contact law's coefficients, and a larger plate (for a pile
#: that spreads further than the preparation's plate); not those that fix the particles, the time
#: step or the prepared overlaps.  The code calls them ``collapse_set`` throughout (a flat, sorted
#: dict, ``{"f": 15.0, "tangential": "no_history"}``); the users' spellings map to it here:
#:
#: * a campaign spec's TOML table ``[collapse_overrides]`` (:class:`dem.campaign.spec.CampaignSpec`);
#: * the command line's ``dem column collapse --collapse-set KEY=VALUE`` (repeated);
#: * the records: a collapse's ``params.json`` key ``set`` (it names the run), ``timing.json`` and
#:   ``result.json`` key ``collapse_set``.
COLLAPSE_SET_KEYS = ("f", "friction", "wall_friction", "tube_friction", "restitution", "rolling_friction",
                     "tangential", "normal", "hooke_velocity", "kt_over_kn", "plate_half_width")


def check_collapse_set(items) -> dict:
    """A collapse set (``KEY=VALUE`` strings or a mapping; see :data:`COLLAPSE_SET_KEYS`), checked by
    :data:`~.params.PARAMS`, flat and sorted: ``{"f": 15.0, "tangential": "no_history"}``.  A
    parameter outside :data:`COLLAPSE_SET_KEYS` is a one-line InputError."""
    parsed = parse_overrides(items)
    flat = {**parsed.pop("material", {}), **parsed}
    for key in flat:
        if key not in COLLAPSE_SET_KEYS:
            raise InputError(f"{key} cannot differ between a preparation and its collapse (it fixes the particles, "
                             f"the time step or the packing); a collapse may set {', '.join(COLLAPSE_SET_KEYS)}")
    return {k: float(v) if isinstance(v, (int, float)) else v for k, v in sorted(flat.items())}


def with_collapse_set(spec: ColumnSpec, items) -> ColumnSpec:
    """``spec`` (a preparation's) with a collapse set applied (:func:`check_collapse_set`)."""
    flat = check_collapse_set(items)
    if not flat:
        return spec
    material = {k: v for k, v in flat.items() if PARAM[k].material}
    column = {k: v for k, v in flat.items() if not PARAM[k].material}
    out = replace(spec, **column, material=replace(spec.material, **material))
    out.validate()
    check_plate(spec, out)
    return out


def check_gamma(gamma) -> float:
    """A collapse's Gamma (peak plate acceleration over g) as a float in :data:`~.params.GAMMA_RANGE`,
    or an InputError."""
    lo, hi = GAMMA_RANGE
    if not (isinstance(gamma, (int, float)) and not isinstance(gamma, bool) and math.isfinite(gamma)
            and lo < gamma <= hi):
        raise InputError(f"gamma must be in ({lo:g}, {hi:g}], got {gamma!r}")
    return float(gamma)


def check_tube_removal(value) -> str:
    """A collapse's tube removal, one of TUBE_REMOVALS, or an InputError."""
    if value not in TUBE_REMOVALS:
        raise InputError(f"tube_removal must be one of {', '.join(TUBE_REMOVALS)}, got {value!r}")
    return value


def check_same_column(prep: ColumnSpec, collapse: ColumnSpec, collapse_set: dict) -> None:
    """A collapse simulates its preparation's spec with its own settings (``collapse_set``) and
    record length only: a spec that differs in anything else (``chunk_periods``, ``stop_fraction``,
    the ramp, ...) would be run under the name of another collapse, so it is an InputError."""
    def flat(spec):
        d = spec.normalised()
        return {**{k: v for k, v in d.items() if k != "material"}, **d["material"]}

    want, got = flat(with_collapse_set(prep, collapse_set)), flat(collapse)
    diff = sorted(k for k in set(want) | set(got) if k != "t_collapse" and want.get(k) != got.get(k))
    if diff:
        shown = ", ".join(f"{k} ({got.get(k)!r}, the preparation's {want.get(k)!r})" for k in diff)
        raise InputError(f"the collapse's column spec must be its preparation's, but differs in {shown}; give a "
                         f"collapse's own settings as collapse_set ({', '.join(COLLAPSE_SET_KEYS)})")


def check_plate(prep: ColumnSpec, collapse: ColumnSpec) -> None:
    """A collapse's plate may be wider than its preparation's, never narrower (the domain only grows)."""
    if collapse.plate_half_width < prep.plate_half_width:
        raise InputError(f"plate_half_width must be >= the preparation's {prep.plate_half_width:g} m "
                         f"(the domain only grows), got {collapse.plate_half_width:g}")


def normalised_shape_spec(shape: dict | None) -> dict:
    """A particle family as stored in a ColumnSpec: {} for the u (so that u-runs keep their
    names), else :func:`dem.geometry.shape_spec`'s dict with numbers as floats (vertices as
    lists of floats)."""
    if not shape:
        return {}
    if not isinstance(shape, dict) or "shape" not in shape:
        raise InputError(f"shape must be a table with a 'shape' key (u, z, bent, c, polyline), got {shape!r}")
    extra = set(shape) - {"shape", "angle", "arc_angle", "arc_segments", "vertices"}
    if extra:
        raise InputError(f"shape: unknown keys {sorted(extra)}; allowed shape, angle, arc_angle, arc_segments, "
                         "vertices")
    kw = {k: v for k, v in shape.items() if k != "shape"}
    if isinstance(kw.get("vertices"), str):
        kw["vertices"] = parse_vertices(kw["vertices"]).tolist()
    spec = shape_spec(shape["shape"], **kw)
    for key in ("angle", "arc_angle"):
        if key in spec:
            spec[key] = float(_shape_number(key, spec[key]))
    if "arc_segments" in spec:
        segments = _shape_number("arc_segments", spec["arc_segments"])
        if not segments.is_integer():
            raise InputError(f"arc_segments must be a whole number of segments, got {spec['arc_segments']!r}")
        spec["arc_segments"] = int(segments)
    if "vertices" in spec:
        spec["vertices"] = [[float(x) for x in v] for v in spec["vertices"]]
    return spec


def _shape_number(key, value):
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError(f"shape {key} must be a number, got {value!r}") from None


def shape_label(spec: dict) -> str:
    """Run-name label of a particle family: "" for the u, "z", "bent60", "c180k8", "poly-<8 hex>"."""
    import hashlib
    import json

    if not spec:
        return ""
    kind = spec["shape"]
    if kind == "bent":
        return f"bent{spec['angle']:g}"
    if kind == "c":
        return f"c{spec['arc_angle']:g}" + (f"k{spec['arc_segments']}" if "arc_segments" in spec else "")
    if kind == "polyline":
        return "poly-" + hashlib.sha256(json.dumps(spec["vertices"]).encode()).hexdigest()[:8]
    return kind


def column_spec(lw: float, seed: int = 1, preset: str = "quick", shape: dict | None = None,
                **overrides) -> ColumnSpec:
    """A validated :class:`ColumnSpec` from a preset and overrides (checked by :data:`PARAMS`;
    material keys may be given flat, ``youngs=1e8``, or as ``material={...}``).  ``shape``: the
    particle's family as :func:`dem.geometry.shape_spec` gives it (None or {} for the u)."""
    preset = PARAM["preset"].parse(preset)
    base, over = parse_overrides(PRESETS[preset]), parse_overrides(overrides)
    material = {**base.pop("material", {}), **over.pop("material", {})}  # overrides refine the preset's material
    spec = ColumnSpec(lw=PARAM["lw"].parse(lw), seed=PARAM["seed"].parse(seed), preset=preset,
                      **{**base, **over}, material=Material(**material), shape_spec=normalised_shape_spec(shape))
    spec.validate()
    return spec


def parameter_table() -> str:
    """:data:`PARAMS` as a Markdown table, with the presets' values (docs/dem.md)."""
    specs = {name: column_spec(0.4, 1, name) for name in PRESETS}
    head = "| parameter | type | unit | allowed | " + " | ".join(f"`{n}`" for n in PRESETS) + " | meaning |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for p in PARAMS:
        cells = []
        for spec in specs.values():
            v = getattr(spec.material if p.material else spec, p.name)
            cells.append("—" if p.name == "lw" else f"{v:g}" if p.kind is not str else v)
        lines.append(f"| `{p.name}` | {p.kind.__name__} | {p.unit or '—'} | {p.range.replace('|', ', ')} | "
                     + " | ".join(cells) + f" | {p.meaning} |")
    return "\n".join(lines) + "\n"


def spec_of_record(record: dict) -> ColumnSpec:
    """The ColumnSpec whose :meth:`ColumnSpec.normalised` is ``record`` (a preparation's
    ``params.json`` "spec"); parameters left out of it take their defaults, as when it was made."""
    d = dict(record)
    lw, seed, preset, shape = d.pop("lw"), d.pop("seed"), d.pop("preset"), d.pop("shape_spec", {})
    return column_spec(lw, seed, preset, shape=shape, **d)
