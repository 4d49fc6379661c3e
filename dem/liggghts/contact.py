"""The contact physics of a column's decks: the LIGGGHTS contact model and its coefficients.

Hertz-Mindlin (or constant springs, ``hooke/stiffness``) with tangential history, and
elastic-plastic rolling resistance (EPSD2) when asked for; SI units (N/m, 1/s, Pa).
"""
from __future__ import annotations

import math

from .clump import clump_spheres, clump_volume
from .specs import ColumnSpec


def contact_context(spec: ColumnSpec) -> dict:
    """The decks' contact context: the material (``mat``), the pair and wall model
    (``contact_model``) and, for ``hooke/stiffness``, its springs (:func:`hooke_stiffness`; else None)."""
    m = spec.material
    return {
        "mat": {"youngs": m.youngs, "poisson": m.poisson, "restitution": m.restitution, "friction": m.friction,
                "wall_friction": m.wall_friction, "tube_friction": m.tube_friction, "density": m.density,
                "rolling_friction": m.rolling_friction},
        "contact_model": f"model {m.normal} tangential {m.tangential}"
                         + (" rolling_friction epsd2" if m.rolling_friction > 0 else ""),
        "springs": hooke_stiffness(spec) if m.normal == "hooke/stiffness" else None,
    }


def hooke_stiffness(spec: ColumnSpec) -> dict:
    """The constant springs of ``model hooke/stiffness``, per atom-type pair (1 staples, 2 plate, 3 tube):
    {"kn", "kt", "gamman", "gammat"}, each 3 x 3 nested lists.

    kn (N/m) is LIGGGHTS hooke's rule: the linear spring that reaches the Hertz contact's peak overlap in a
    head-on impact at ``hooke_velocity``, kn = 16/15 Y* sqrt(R*) (15 m* v^2 / (16 Y* sqrt(R*)))^(1/5), with
    Y* = E / (2 (1 - nu^2)), R* = r/2 and m* = M/2 between staples (M: a staple's mass, the rigid body's,
    as LIGGGHTS's pair uses it) and R* = r, m* = M against a wall.  kt = kt_over_kn kn (0: Hertz-Mindlin's
    ratio of its two springs in LIGGGHTS, 8 G* / (4/3 Y*) = 3 (1 - nu) / (2 - nu)).  The dampings (1/s;
    LIGGGHTS multiplies them by m*) give the coefficient of restitution e of a linear spring-dashpot,
    gamman = 2 zeta sqrt(kn / m*) with zeta = -ln e / sqrt(pi^2 + ln^2 e), and gammat = gamman sqrt(kt / kn)
    (the same damping ratio, as Hertz-Mindlin's)."""
    m = spec.material
    r = spec.section_thickness * spec.D / 2
    mass = m.density * clump_volume(clump_spheres(spec))
    y_eff = m.youngs / (2 * (1 - m.poisson**2))
    ratio = m.kt_over_kn or 3 * (1 - m.poisson) / (2 - m.poisson)
    log_e = math.log(m.restitution)
    zeta = -log_e / math.sqrt(math.pi**2 + log_e**2)
    v = m.hooke_velocity

    def springs(r_eff, m_eff):
        sq = math.sqrt(r_eff)
        kn = 16 / 15 * y_eff * sq * (15 * m_eff * v**2 / (16 * y_eff * sq)) ** 0.2
        gn = 2 * zeta * math.sqrt(kn / m_eff)
        return {"kn": kn, "kt": ratio * kn, "gamman": gn, "gammat": gn * math.sqrt(ratio)}

    pair, wall = springs(r / 2, mass / 2), springs(r, mass)
    # staple-staple on the diagonal's first entry; every pair with a wall type takes the wall's springs
    # (walls never meet walls)
    return {key: [[pair[key] if (i, j) == (0, 0) else wall[key] for j in range(3)] for i in range(3)]
            for key in pair}
