"""DEM of u-particle columns with LIGGGHTS.

The column: :mod:`.specs` (ColumnSpec), :mod:`.params` (the parameter table), :mod:`.presets`.
The two stages, :mod:`.preparation` and :mod:`.collapse`, on :mod:`.stage` (their life cycle),
:mod:`.results` (their records), :mod:`.resume` and :mod:`.checkpoint` (resuming from
checkpoints), :mod:`.layout` (the pour), :mod:`.contact` (the contact model), :mod:`.markers`
(the decks' log lines), :mod:`.rundirs` (their run names).  Around them: clumps, meshes, poses,
decks, the runner and its progress bar.
"""
