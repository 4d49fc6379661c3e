"""The MuJoCo engine: rigid staples made of exact capsules, with true static friction.

Optional (``pip install 'dem-entangled[mujoco]'``): :mod:`dem.mujoco.model` builds the MJCF model
from a ColumnSpec and the staples' poses, :mod:`dem.mujoco.truths` checks it against closed forms,
:mod:`dem.mujoco.collapse` collapses a LIGGGHTS-prepared column as a stage of the toolkit, whose
engine process is ``python -m dem.mujoco RUN_DIR`` (:mod:`dem.mujoco.driver`, with its checkpoints
:mod:`dem.mujoco.checkpoint`, frames :mod:`dem.mujoco.frames` and contact counts
:mod:`dem.mujoco.coulomb`) (docs/dem-engines.md).
Nothing here imports ``mujoco`` at import time.
"""
