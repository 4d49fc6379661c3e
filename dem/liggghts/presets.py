"""The column presets: named parameter sets that a ColumnSpec starts from (``--preset``).

Each preset's values are overrides of :class:`~.specs.ColumnSpec`'s defaults, checked by
:data:`~.params.PARAMS` when a spec is made (:func:`~.specs.column_spec`).
"""
from __future__ import annotations

#: Presets.  ``quick``: a small column for qualitative comparisons of shapes by
#: t50 on a laptop (a preparation and two collapses in a few minutes);
#: ``paper``: the experiment's column and protocol, for clusters.
PRESETS: dict[str, dict] = {
    # the defaults of ColumnSpec; its time step, 0.2 Rayleigh times: t50, tau and the floor agree
    # with 0.1 within the replica spread at half the cost (docs/dem-validity.md, "Time step")
    "quick": {"dt_fraction": 0.2},
    # the quick column with the experiment's preparation: 20 s of shaking at Gamma = 2 to the target
    # height, and 20 s records (docs/dem-validity.md, section 3.1): against
    # quick's 0.3 s it doubles tau, brings a Gamma dependence (Delta' 4.25 [2.80, 5.70] against 1.18
    # [-1.21, 3.79]) and sets the aspect ratio to the experiment's; it costs ~1,200 core-s per preparation
    "protocol": {
        "dt_fraction": 0.2,
        "t_prep": 20.0,
        "t_collapse": 20.0,
        "phi_prep": 0.195,
        "height_tolerance": 0.05,
        "t_topup": 2.0,
        "prep_dump_periods": 15,
    },
    # the experiment's column and protocol; E = 1e8 Pa (closer to steel than 1e7, which lets the
    # column slump further at Gamma = 1.5: docs/dem-validity.md, "Stiffness"), time step 0.1
    "paper": {
        "dt_fraction": 0.1,
        "material": {"youngs": 1.0e8},
        "tube_diameter": 0.044,
        "column_height": 0.03,
        "t_prep": 20.0,
        "t_collapse": 1200.0,
        "t_settle": 0.3,
        "plate_half_width": 0.15,
        # the experiment's h0 is the height of the *prepared* column: pour the number of bodies that fills it
        # at the phi_f measured after 20 s, then top up to within 5 % (docs/dem-validity.md, section 3.1)
        "phi_prep": 0.195,
        "height_tolerance": 0.05,
    },
}
