"""The geometry of a preparation's pour: how many bodies, in which waves, from which region, in
which domain (SI units, m and s)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from .specs import G, ColumnSpec


@dataclass(frozen=True)
class PourLayout:
    """Where and how a column is poured.

    ``n_target``: the bodies that size the waves; ``pour_count``: the bodies a pour to a count
    stops at (0: the pour goes on to the target height); ``per_wave``: bodies per wave, at most
    ``max_waves`` waves, each given ``t_wave`` s to fall and settle; ``fill``: each wave's
    insertion region (the deck's context: ``radius``, ``zlo``, ``zhi``, m; ``vz``, m/s; ``gap``
    and ``zlo_max``, m: the region starts a wire diameter above the pile, at most at ``zlo_max``);
    ``tube_height`` (m); ``box``: the domain (``xlo`` ... ``zhi``, m)."""

    n_target: int
    pour_count: int
    per_wave: int
    max_waves: int
    t_wave: float
    fill: dict
    tube_height: float
    box: dict


def pour_layout(spec: ColumnSpec, v_clump: float | None = None) -> PourLayout:
    """Geometry of the pour: body count, insertion region, waves, box.

    With ``spec.phi_prep > 0`` the pour stops at ``pour_count`` bodies (the number that
    fills ``column_height`` at ``phi_prep``; ``v_clump``, m^3, is a body's volume), and the
    insertion region starts above the loose pile that number is expected to make; the deck
    raises it above the pile if the pile is higher (LIGGGHTS's insert/pack counts the bodies
    already in its region).
    """
    shape = spec.shape
    D = spec.D
    R_t = spec.tube_diameter / 2
    v_p = shape.volume
    n_target = max(1, int(math.ceil(spec.phi_guess * math.pi * R_t**2 * spec.column_height / v_p)))  # sizes waves
    pour_count = 0
    loose = 1.0  # height of the poured pile, in column heights
    if spec.phi_prep > 0:
        pour_count = max(1, int(math.ceil(spec.phi_prep * math.pi * R_t**2 * spec.column_height
                                          / (v_clump or v_p))))
        n_target = max(n_target, pour_count)
        loose = max(1.0, 1.3 * spec.phi_prep / spec.phi_guess)  # a poured pile is looser than phi_guess
    extent = 2 * shape.bounding_radius + D
    r_fill = R_t - D
    h_fill = max(2.0 * extent, 2.0 * spec.column_height)
    z_lo = loose * spec.column_height + 0.5 * extent
    z_hi = z_lo + h_fill
    per_wave = max(1, int(0.04 * math.pi * r_fill**2 * h_fill / v_p))
    vz = -0.5
    t_fall = (vz + math.sqrt(vz * vz + 2 * G * z_hi)) / G + 0.1  # fall, then settle before the height check
    xy = plate_box(spec.plate_half_width)
    return PourLayout(
        n_target=n_target, pour_count=pour_count, per_wave=per_wave,
        max_waves=4 * int(math.ceil(n_target / per_wave)) + 4,
        t_wave=t_fall,
        fill={"radius": r_fill, "zlo": z_lo, "zhi": z_hi, "vz": vz, "gap": D, "zlo_max": z_hi - extent},
        tube_height=z_hi + D,
        box={"xlo": xy["lo"], "xhi": xy["hi"], "ylo": xy["lo"], "yhi": xy["hi"], "zlo": -0.01, "zhi": z_hi + 0.01},
    )


def plate_box(half_width: float) -> dict:
    """The domain's extent in x and y (m) around a plate of this half width: 5 % beyond its edges."""
    return {"lo": -1.05 * half_width, "hi": 1.05 * half_width}
