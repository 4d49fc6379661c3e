"""The table of column parameters: each one's type, unit, allowed range and meaning.

:data:`PARAMS` is the one table that the command line (``--set``), campaign specs
(``[overrides]``), the presets, :meth:`~.specs.ColumnSpec.validate` and docs/dem.md
(:func:`~.specs.parameter_table`) all go by.  SI units throughout (m, s, kg, Pa).
"""
from __future__ import annotations

import difflib
import math
from dataclasses import asdict, dataclass, is_dataclass

from ..errors import InputError
from ..geometry import LW_MIN_NONZERO, LW_RANGE
from .presets import PRESETS

#: Allowed ranges of the vibration parameters: the peak acceleration Gamma (g) and the frequency (Hz).
GAMMA_RANGE = (0.0, 10.0)
FREQ_RANGE = (1.0, 1000.0)


@dataclass(frozen=True)
class Param:
    """One column parameter: its type, unit, allowed range and meaning.

    ``range`` is an interval, ``(lo, hi]`` with ``(``/``)`` open and ``[``/``]``
    closed ends (``inf`` for no bound), or the allowed words, ``a|b``.
    """

    name: str
    kind: type  # float, int or str
    unit: str  # "" when dimensionless
    range: str
    meaning: str
    material: bool = False  # a field of Material (set flat: youngs=1e8)

    @property
    def span(self) -> str:
        """The range with its unit, as the docs give it."""
        return f"{self.range} {self.unit}" if self.unit else self.range

    @property
    def phrase(self) -> str:
        """The range as error messages say it: "in [0, 1]", or "0 or in [1e-06, 1.3]"."""
        parts = [part if part[0] not in "([" else f"in {part}" for part in self.range.split(" or ")]
        return " or ".join(parts) + (f" {self.unit}" if self.unit else "")

    def contains(self, v: float) -> bool:
        """Whether ``v`` is in the range: an interval, or alternatives joined by " or " (each an
        interval or a single number, as l/w's "0 or [1e-06, 1.3]")."""
        return any(_within(part, v) for part in self.range.split(" or "))

    def parse(self, value):
        """``value`` (a number, or a string from the command line) as this parameter's
        type, checked against its range; anything else raises a one-line InputError."""
        if self.kind is str:
            words = self.range.split("|")
            if value not in words:
                raise InputError(f"{self.name} must be one of {', '.join(words)}, got {value!r}")
            return value
        number = _number(value)
        whole = self.kind is int
        if number is None or not math.isfinite(number) or (whole and number != int(number)):
            sep = " " if self.phrase.startswith("in ") else ": "
            raise InputError(f"{self.name} must be {'an integer' if whole else 'a number'}{sep}{self.phrase}, "
                             f"got {value!r}")
        if not self.contains(number):
            raise InputError(f"{self.name} must be {self.phrase}, got {number:g}")
        return int(number) if whole else number


def _within(interval: str, v: float) -> bool:
    if interval[0] not in "([":
        return v == float(interval)
    lo, hi = (float(x) for x in interval[1:-1].split(","))
    return ((lo < v) if interval[0] == "(" else (lo <= v)) and ((v < hi) if interval[-1] == ")" else (v <= hi))


def _number(value) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, str):
        try:
            return float(value.strip())
        except ValueError:
            return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


#: The largest seed of a pour: LIGGGHTS's prime seeds, ~7.9e6 x seed, must fit a 32-bit integer.
SEED_MAX = 250

#: Every column parameter (the fields of ColumnSpec and Material), in one table: ``--set``,
#: campaign ``[overrides]``, the presets, ColumnSpec.validate() and the table in docs/dem.md
#: (:func:`~.specs.parameter_table`) all go by it.  Ranges come from physics and from LIGGGHTS.
PARAMS: tuple[Param, ...] = (
    Param("lw", float, "", f"{LW_RANGE[0]:g} or [{LW_MIN_NONZERO:g}, {LW_RANGE[1]:g}]",
          "arm length over backbone length, l/w (--lw)"),
    Param("seed", int, "", f"[0, {SEED_MAX}]", "seed of the pour (--seed); LIGGGHTS's prime seeds, ~7.9e6 x seed, must fit "
                                      "a 32-bit integer"),
    Param("preset", str, "", "|".join(PRESETS), "base parameter set (--preset)"),
    Param("w", float, "m", "[0.001, 1]", "backbone length between the arms' centre lines"),
    Param("d_over_w", float, "", "[0.001, 0.5)", "rod diameter D over w"),
    Param("spacing", float, "D", "[0.1, 2]", "sphere spacing along the centre line (at most 2 x section_thickness)"),
    Param("section_thickness", float, "D", "[0.2, 3]", "sphere diameter: the rod's thickness normal to the u's plane"),
    Param("section_width", float, "D", "[0.2, 3]", "the rod's width in the u's plane (>= section_thickness; wider: "
                                                   "parallel sphere chains, a flat rod)"),
    Param("tube_diameter", float, "m", "(0, 10]", "inner diameter of the tube (>= 1.2 x the particle's width)"),
    Param("column_height", float, "m", "(0, 10]", "target height h0 of the prepared column (>= D)"),
    Param("phi_guess", float, "", "(0, 0.6]", "packing fraction that sizes the pour's waves"),
    Param("f", float, "Hz", f"({FREQ_RANGE[0]:g}, {FREQ_RANGE[1]:g}]", "vibration frequency"),
    Param("gamma_prep", float, "g", f"({GAMMA_RANGE[0]:g}, {GAMMA_RANGE[1]:g}]",
          "peak acceleration of the in-tube shaking, Gamma = A omega^2 / g"),
    Param("t_prep", float, "s", "(0, 1e5]", "in-tube shaking after the ramp"),
    Param("t_collapse", float, "s", "(0, 1e5]", "free-standing vibration after the ramp (a collapse's record)"),
    Param("t_settle", float, "s", "[0, 1e5]", "settling after the last wave of the pour"),
    Param("t_rest", float, "s", "[0, 1e5]", "rest after the shaking, before the restart is written"),
    Param("ramp_periods", int, "periods", "[1, 1000]", "linear amplitude ramp at the start of every vibration"),
    Param("stop_fraction", float, "", "[0, 1)", "a collapse stops once h/h0 falls below this (0: never early)"),
    Param("chunk_periods", int, "periods", "[1, 1000]", "how often a collapse checks its stop rule; the runs that "
          "a preparation's first shaking is split into"),
    Param("plate_half_width", float, "m", "(0, 10]", "half width of the vibrating plate (>= tube_diameter)"),
    Param("dt_fraction", float, "", "(0, 0.3]", "time step: at most this fraction of a sphere's Rayleigh time"),
    Param("phi_prep", float, "", "[0, 0.6]", "> 0: pour the bodies that fill column_height at this packing fraction"),
    Param("height_tolerance", float, "", "[0, 0.5]", "> 0: top up until the height is within this fraction of "
                                                     "column_height"),
    Param("t_topup", float, "s", "(0, 1e5]", "shaking after each top-up"),
    Param("max_topups", int, "", "[0, 20]", "at most this many top-ups"),
    Param("prep_dump_periods", int, "periods", "[0, 1000000]", "> 0: a frame of the preparation every this many "
                                                               "periods"),
    Param("density", float, "kg/m^3", "(0, 100000]", "density of the rod (steel 7850)", material=True),
    Param("youngs", float, "Pa", "(0, 1e12]", "Young's modulus (reduced from steel's 2e11 for the time step)",
          material=True),
    Param("poisson", float, "", "(0, 0.5)", "Poisson's ratio", material=True),
    Param("restitution", float, "", "(0.05, 1]", "coefficient of restitution, every pair (LIGGGHTS: > 0.05)",
          material=True),
    Param("friction", float, "", "[0, 2]", "sliding friction coefficient, particle-particle", material=True),
    Param("wall_friction", float, "", "[0, 2]", "sliding friction coefficient, particle-plate", material=True),
    Param("tube_friction", float, "", "[0, 2]", "sliding friction coefficient, particle-tube", material=True),
    Param("rolling_friction", float, "", "[0, 1]", "rolling resistance coefficient (EPSD2), every pair; 0: none",
          material=True),
    Param("tangential", str, "", "history|no_history", "LIGGGHTS tangential model, every pair and wall: the "
          "Mindlin spring with its history per sphere pair, or none (viscous-Coulomb)", material=True),
    Param("normal", str, "", "hertz|hooke/stiffness", "LIGGGHTS normal model, every pair and wall: Hertz (the "
          "stiffnesses grow as the square root of the overlap), or linear springs of constant kn and kt", material=True),
    Param("hooke_velocity", float, "m/s", "(0, 10]", "hooke/stiffness: kn gives the Hertz contact's peak overlap in a "
          "head-on impact at this speed (LIGGGHTS hooke's rule)", material=True),
    Param("kt_over_kn", float, "", "[0, 10]", "hooke/stiffness: kt / kn; 0: Hertz-Mindlin's ratio 3 (1 - nu) / (2 - nu)",
          material=True),
)
PARAM = {p.name: p for p in PARAMS}
#: Parameters set by their own arguments (--lw, --seed, --preset), not as overrides.
POSITIONAL = ("lw", "seed", "preset")


def parse_overrides(items) -> dict:
    """Column overrides, parsed and checked by :data:`PARAMS`, as keyword arguments of
    :func:`~.specs.column_spec`: material keys go into ``"material"``.

    ``items``: ``KEY=VALUE`` strings (``--set``) or a mapping (a campaign's ``[overrides]``,
    a preset; a nested ``material`` table is allowed).  Raises a one-line InputError
    naming the key, the value and the range.
    """
    pairs = []  # (key, value, given inside a material table)
    typed = isinstance(items, dict)  # a mapping's values carry their type; --set's are all strings
    if typed:
        for key, value in items.items():
            if key == "material" and is_dataclass(value):  # a Material
                value = asdict(value)
            if key == "material" and isinstance(value, dict):
                pairs += [(k, v, True) for k, v in value.items()]
            else:
                pairs.append((key, value, False))
    else:
        for item in items or []:
            if "=" not in item:
                raise InputError(f"--set takes KEY=VALUE, got {item!r}")
            key, value = (part.strip() for part in item.split("=", 1))
            pairs.append((key, value, False))
    out: dict = {}
    for key, value, in_material in pairs:
        p = PARAM.get(key)
        if p is None or key in POSITIONAL:
            if p is not None:
                raise InputError(f"{key} is not an override: set it with --{key} (or the campaign's own key)")
            near = difflib.get_close_matches(str(key), list(PARAM), n=1)
            raise InputError(f"unknown column parameter {key!r}" + (f" (did you mean {near[0]}?)" if near else "")
                             + "; `dem column params` lists them")
        if in_material and not p.material:
            raise InputError(f"{key} is not a material parameter (set it outside the material table)")
        if typed and p.kind is not str and isinstance(value, str):  # TOML has numbers: "30" is a slip
            sep = " " if p.phrase.startswith("in ") else ": "
            raise InputError(f"{key} must be {'an integer' if p.kind is int else 'a number'}{sep}{p.phrase}, "
                             f"got the string {value!r} (write it without quotes)")
        if p.material:
            out.setdefault("material", {})[key] = p.parse(value)
        else:
            out[key] = p.parse(value)
    return out
